#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Solve records, to check that a refactoring leaves every answer bit-identical.

``python bench/solve_records.py OUT.json`` solves 24 fixed scenes (4 arms x 6: unloaded,
tip loads, gravity, cables; cold, warm from it, and with sensitivities) and writes the
backbones and tip Jacobians as exact hex floats with the iteration and evaluation counts
and the messages.  Run it in two trees (``PYTHONPATH=<tree>``) and compare with
``python bench/solve_records.py --compare A.json B.json`` (prints every field that
differs; exit 1 if any).
"""
import json
import sys

import numpy as np


def record(path: str) -> None:
    import softarm_model as sm
    out = {}
    rng = np.random.default_rng(5)
    scenes = []
    for name in ('planar_30mm', 'spatial_40mm', 'planar_two_segment', 'four_segment_tapered'):
        arm = sm.load_arm(name)
        for k in range(6):
            p = rng.uniform(0, 90e3, len(arm.channels))
            f = rng.normal(0, 0.2, 3)
            loads = [sm.Loads(), sm.Loads(tip_force=tuple(f)),
                     sm.Loads(gravity=(0, 0, -9.81), tip_force=tuple(f)),
                     sm.Loads(cables=(sm.Cable(0.3, (0.1, 0.0, 0.0)),))][k % 4]
            scenes.append((name, arm, p, loads))
    for i, (name, arm, p, loads) in enumerate(scenes):
        st = sm.solve(arm, p, loads)
        rec = dict(converged=bool(st.converged), method=st.method, it=int(st.iterations),
                   ev=int(st.evaluations), bb=[float(x).hex() for x in np.ravel(st.backbone)],
                   msg=('' if st.converged else st.message))
        if st.converged:
            warm = sm.solve(arm, p * 1.01, loads, start=st)
            rec['warm'] = [float(x).hex() for x in np.ravel(warm.backbone)]
            sens = sm.solve(arm, p, loads, sensitivities=True)
            if sens.sensitivities is not None:
                rec['jac'] = [float(x).hex() for x in np.ravel(sens.tip_jacobian)]
        out[f'{i}:{name}'] = rec
    with open(path, 'w') as fh:
        json.dump(out, fh)
    print(f'{len(out)} scenes, {sum(r["converged"] for r in out.values())} converged')


def compare(a_path: str, b_path: str) -> int:
    with open(a_path) as fa, open(b_path) as fb:
        a, b = json.load(fa), json.load(fb)
    diff = [(k, f) for k in a for f in a[k] if a[k][f] != b.get(k, {}).get(f)]
    for k, f in diff:
        print('differs:', k, f)
    print(f'{len(a)} scenes, {sum(len(r) for r in a.values())} fields, {len(diff)} differ')
    return 1 if diff else 0


if __name__ == '__main__':
    if sys.argv[1:2] == ['--compare']:
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    record(sys.argv[1])
