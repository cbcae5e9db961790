#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Inverse statics timing (issue 12's targets: median <= 5 ms cold, <= 1 ms tracking).

Per scene of ``test/model/test_inverse.py``: the library is built by a first call, then 40
reachable targets (forward solves at random pressures) are solved cold, and a 200-point
path is tracked warm (each target started from the previous answer).  Prints medians and
writes ``bench/out/inverse.json``.  Usage: ``python bench/bench_inverse.py``.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

import softarm_model as sm

G = (0.0, 0.0, -9.81)
SCENES = {'planar': ('planar_30mm', sm.Loads(tip_force=(-0.3, 0.0, 0.0))),
          'spatial': ('spatial_40mm', sm.Loads(gravity=G, tip_force=(0.0, 0.0, -0.1)))}
OUT = Path(__file__).resolve().parent / 'out'


def _targets(arm, loads, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        st = sm.solve(arm, rng.uniform(0, arm.law.p_max, len(arm.channels)), loads)
        if st.converged:
            out.append(st.tip_position)
    return out


def main() -> int:
    rows = {}
    for scene, (name, loads) in SCENES.items():
        arm = sm.load_arm(name)
        targets = _targets(arm, loads, 40, seed=11)
        t0 = time.perf_counter()
        sm.inverse(arm, targets[0], loads)                  # builds the library
        library_s = time.perf_counter() - t0
        cold, errors = [], []
        for t in targets:
            t0 = time.perf_counter()
            r = sm.inverse(arm, t, loads)
            cold.append(time.perf_counter() - t0)
            errors.append(r.tip_error)
        home = sm.solve(arm, np.full(len(arm.channels), 30e3), loads).tip_position
        r = sm.inverse(arm, home, loads)
        track = []
        for k in range(200):
            d = np.array([0.01 * np.sin(k / 20), 0.0 if arm.planar else 0.01 * np.sin(k / 30),
                          0.005 * (np.cos(k / 25) - 1)])
            t0 = time.perf_counter()
            r = sm.inverse(arm, home + d, loads, start=r)
            track.append(time.perf_counter() - t0)
            errors.append(r.tip_error)
        rows[scene] = dict(library_s=library_s, cold_median_ms=1e3 * float(np.median(cold)),
                           tracking_median_ms=1e3 * float(np.median(track)),
                           max_tip_error_m=float(max(errors)))
        print(f"{scene:8s} library {library_s:.2f} s, cold median "
              f"{rows[scene]['cold_median_ms']:.2f} ms, tracking median "
              f"{rows[scene]['tracking_median_ms']:.3f} ms, worst tip error "
              f"{rows[scene]['max_tip_error_m'] * 1e3:.4f} mm")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / 'inverse.json').write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
