#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Do cold 3-D solves end where the load path ends?  A seeded random check.

A cold solve means "pressurize, then load".  Per scene (a bundled arm at random pressures,
0 for a channel in a quarter of the draws; a random tip force, N(0, 0.4 N) per component;
gravity in half of them) this compares ``solve`` with the end of a ``load_at_pressure``
ramp of ``--ramp`` warm steps, and checks the stability of what ``solve`` returned (the
tip-compliance test of its sensitivities).  Counts: on the ramp's end (1e-6 m), elsewhere,
unstable, failed where the ramp converged, failed with the ramp; and the solve times.
Usage: ``python bench/load_path.py [--n 600] [--ramp 400] [--jobs 2]`` (about 4 minutes on
the 2-core VM).  Writes ``bench/out/load_path.json``.
"""
from __future__ import annotations

import argparse
import collections
import json
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

import softarm_model as sm

OUT = Path(__file__).resolve().parent / 'out'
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


def run(args):
    k, ramp_steps = args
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
    unstable = False
    if st.converged:
        sens = sm.solve(arm, p, loads, sensitivities=True).sensitivities
        unstable = bool(sens.unstable)
    return k, verdict, unstable, st.method, dt


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--n', type=int, default=600)
    ap.add_argument('--ramp', type=int, default=400, help='load ramp steps')
    ap.add_argument('--jobs', type=int, default=2)
    a = ap.parse_args()
    sm.warm_up()
    with mp.get_context('spawn').Pool(a.jobs) as pool:
        res = pool.map(run, [(k, a.ramp) for k in range(a.n)], chunksize=10)
    counts = collections.Counter(r[1] for r in res)
    unstable = sum(r[2] for r in res)
    paths = collections.Counter(r[3] for r in res)
    times = np.array([r[4] for r in res])
    out = dict(n=a.n, ramp_steps=a.ramp, verdicts=dict(counts), unstable=unstable,
               methods=dict(paths), median_ms=1e3 * float(np.median(times)),
               mean_ms=1e3 * float(times.mean()))
    OUT.mkdir(exist_ok=True)
    (OUT / 'load_path.json').write_text(json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))


if __name__ == '__main__':
    main()
