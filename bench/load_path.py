#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Do cold solves end where the load path ends, on a stable equilibrium?  A seeded check.

A cold solve means "pressurize, then load".  Per scene (a bundled arm at random pressures,
0 for a channel in a quarter of the draws; a random tip force, N(0, 0.4 N) per component;
gravity in half of them) this compares ``solve`` with the end of a ``load_at_pressure``
ramp of ``--ramp`` warm steps (each snapping where its branch loses its stability, as the
solver does), and reads the answer's stability index.  Counts: on the ramp's end (1e-6
m), elsewhere, unstable answers (index > 0: there must be none), failed where the ramp
converged, failed with it; snapped answers; the solve times.  With ``--confirm``, every
answer elsewhere than the ramp's end is checked by the independent energy model
(``test/energy_model.py``): an equilibrium there, with index 0, and, for a snap, the
model's own descent from the last stable state before it ends at the answer.
Usage: ``python bench/load_path.py [--n 600] [--ramp 400] [--jobs 2] [--confirm]`` (about
6 minutes on the 2-core VM, more with ``--confirm``).  Writes ``bench/out/load_path.json``.
"""
from __future__ import annotations

import argparse
import collections
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

import softarm_model as sm

OUT = Path(__file__).resolve().parent / 'out'
ROOT = Path(__file__).resolve().parents[1]
ARMS = ('planar_20mm', 'planar_30mm', 'planar_40mm', 'planar_50mm', 'planar_60mm',
        'spatial_40mm')


def scene(k: int):
    """(arm name, pressures [Pa], tip force [N], gravity [m/s^2]) of scene ``k``."""
    rng = np.random.default_rng(1000 + k)
    name = ARMS[k % len(ARMS)]
    arm = sm.load_arm(name)
    p = [0.0 if rng.random() < 0.25 else float(rng.uniform(0, 90e3)) for _ in arm.channels]
    force = tuple(float(x) for x in rng.normal(size=3) * 0.4)
    gravity = (0.0, 0.0, -9.81) if rng.random() < 0.5 else (0.0, 0.0, 0.0)
    return name, p, force, gravity


def confirm(arm, p, loads, st) -> str:
    """The energy model's verdict on an answer off the ramp's end: 'confirmed' (a stable
    equilibrium of the energy model, and for a snap its descent from the last stable
    state before the last snap lands there), or why not."""
    sys.path.insert(0, str(ROOT / 'test'))
    from scipy.optimize import minimize

    from energy_model import attach_state_map, build, check_state
    idx, _rel, dist, ok, _em, _q = check_state(arm, st, loads)
    if not ok or dist > 2e-3:
        return f'no energy-model equilibrium there ({dist:.1e} m)'
    if idx != 0:
        return f'energy-model index {idx}'
    if not st.snaps or st.snaps[-1].kind == 'lost':
        return 'confirmed'
    ev = st.snaps[-1]
    before = sm.ramp(arm, p, loads.scaled(max(0.0, ev.fraction - 3e-3)),
                     protocol='load_at_pressure', n=60)
    if not before.converged:
        return 'no state before the snap'
    past = loads.scaled(min(1.0, ev.fraction + 2e-3))
    em = attach_state_map(build(arm, before.pressures, past), before)
    q0 = em.from_state(before)
    _g, hs = em._strain_parts(q0)
    d = np.sqrt(np.maximum(np.abs(np.diag(hs)), 1e-12))
    res = minimize(lambda y: em.energy(y / d), q0 * d, jac=lambda y: em.gradient(y / d) / d,
                   method='L-BFGS-B', options=dict(maxiter=3000, gtol=1e-10))
    q, _ok = em.equilibrium(res.x / d)
    target = np.asarray(ev.tip_after)
    miss = min(np.linalg.norm(em.tip(q) - target),
               np.linalg.norm(em.tip(q) - target * [1.0, -1.0, 1.0]))
    return 'confirmed' if miss < 2e-3 else f'descent ends {1e3 * miss:.1f} mm away'


def run(args):
    k, ramp_steps, check = args
    name, p, force, gravity = scene(k)
    arm = sm.load_arm(name)
    loads = sm.Loads(tip_force=force, gravity=gravity)
    ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=ramp_steps)
    t0 = time.perf_counter()
    st = sm.solve(arm, p, loads)
    dt = time.perf_counter() - t0
    if st.converged and ramp.converged:
        verdict = ('on' if np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-6
                   else 'elsewhere')
    elif st.converged:
        verdict = 'converged_where_the_ramp_failed'
    else:
        verdict = 'failed_where_the_ramp_converged' if ramp.converged else 'failed_with_the_ramp'
    unstable = bool(st.converged and st.stability_index != 0)
    verdict_energy = None
    if check and st.converged and verdict != 'on':
        verdict_energy = confirm(arm, p, loads, st)
    return k, verdict, unstable, st.method, dt, bool(st.snapped), verdict_energy


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=600)
    ap.add_argument('--ramp', type=int, default=400, help='load ramp steps')
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--confirm', action='store_true',
                    help='check answers off the ramp\'s end with the energy model')
    a = ap.parse_args()
    sm.warm_up()
    with mp.get_context('spawn').Pool(a.jobs) as pool:
        res = pool.map(run, [(k, a.ramp, a.confirm) for k in range(a.n)], chunksize=10)
    counts = collections.Counter(r[1] for r in res)
    times = np.array([r[4] for r in res])
    out = dict(n=a.n, ramp_steps=a.ramp, verdicts=dict(counts),
               unstable=sum(r[2] for r in res), snapped=sum(r[5] for r in res),
               methods=dict(collections.Counter(r[3] for r in res)),
               median_ms=1e3 * float(np.median(times)), mean_ms=1e3 * float(times.mean()),
               elsewhere=[dict(scene=r[0], energy_model=r[6]) for r in res
                          if r[1] in ('elsewhere', 'converged_where_the_ramp_failed')])
    if a.confirm:
        out['energy_model'] = dict(collections.Counter(r[6] for r in res if r[6]))
    OUT.mkdir(exist_ok=True)
    (OUT / 'load_path.json').write_text(json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
