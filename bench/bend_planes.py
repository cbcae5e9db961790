#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Free against fixed bend plane on the paper's spatial protocols (Section 4.4, Figs. 9-10).

For ``spatial_40mm`` under its own weight, with and without the 0.29 N tip load: actuator 1
ramped 0-100 kPa (Fig. 9), and two neighbouring actuators cross-faded (Fig. 10: a1 falls
from 100 to 0 kPa while a2 rises), each followed warm as the replay does.  Prints the tip
distance between the two models, the whole-length average distance, and the bend-direction
difference at the base; then the largest tip distance with both models solved cold at
every input, and how far the fixed plane's warm sequence strays from its own cold answers
(its false branches).  Usage: ``python bench/bend_planes.py``.
"""
import math

import numpy as np

import softarm_model as sm


def protocols():
    ramp = [{'a1': p} for p in np.linspace(0, 100e3, 26)]
    fade = [{'a1': 100e3 - p, 'a2': p} for p in np.linspace(0, 100e3, 26)]
    dual = [{'a1': a, 'a2': b} for a in (40e3, 70e3, 100e3) for b in (10e3, 20e3, 40e3)]
    return {'a1 ramp (Fig. 9)': ramp, 'a1 -> a2 cross-fade (Fig. 10)': fade,
            'dual pairs a1 in 40-100, a2 in 10-40 kPa': dual}


def main():
    arm = sm.load_arm('spatial_40mm')
    g = (0.0, 0.0, -9.81)
    rows = []
    for lname, loads in (('own weight', sm.Loads(gravity=g)),
                         ('own weight + 0.29 N', sm.Loads(gravity=g, tip_force=(0, 0, -0.29)))):
        for pname, seq in protocols().items():
            free = sm.solve_sequence(arm, seq, loads, bend_plane='free')
            fixed = sm.solve_sequence(arm, seq, loads, bend_plane='fixed')
            cold = [np.linalg.norm(sm.solve(arm, q, loads, bend_plane='free').tip_position
                                   - sm.solve(arm, q, loads, bend_plane='fixed').tip_position)
                    for q in seq]
            fixed_warm_cold = [np.linalg.norm(b.tip_position - sm.solve(
                arm, q, loads, bend_plane='fixed').tip_position) for q, b in zip(seq, fixed)]
            tip, avg, dth = [], [], []
            for a, b in zip(free, fixed):
                if not (a.converged and b.converged):
                    continue
                d = np.linalg.norm(a.plate_positions - b.plate_positions, axis=1)
                tip.append(d[-1])
                avg.append(d.mean())
                if np.hypot(*a.tip_position[:2]) > 5e-3:        # bend direction defined
                    dth.append(abs(math.remainder(a.bend_direction[0] - b.bend_direction[0],
                                                  2 * math.pi)))
            rows.append((lname, pname, len(tip), 1e3 * max(tip), 1e3 * np.mean(tip),
                         1e3 * np.mean(avg), math.degrees(max(dth, default=0.0)),
                         1e3 * np.nanmax(cold), 1e3 * np.nanmax(fixed_warm_cold)))
    print('| load | protocol | states | tip max [mm] | tip mean [mm] | whole-length mean [mm] '
          '| max theta_b diff [deg] | tip max, both cold [mm] | fixed: warm vs cold [mm] |')
    print('|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(f'| {r[0]} | {r[1]} | {r[2]} | {r[3]:.2f} | {r[4]:.2f} | {r[5]:.2f} | '
              f'{r[6]:.2f} | {r[7]:.2f} | {r[8]:.2f} |')


if __name__ == '__main__':
    main()
