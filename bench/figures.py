#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Draw the README figures: model shapes of the paper's arms (bench/figures/arm_shapes.png)
and the free against the fixed bend plane on dual-actuator cases (bend_plane.png)."""
from pathlib import Path

import matplotlib

import softarm_model as sm

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

OUT = Path(__file__).resolve().parent / 'figures'


def main():
    OUT.mkdir(exist_ok=True)
    fig = plt.figure(figsize=(10, 4))
    ax = fig.add_subplot(1, 3, 1)
    arm = sm.load_arm('planar_30mm')
    cable = sm.Loads(cables=(sm.Cable(0.67, (-0.30, 0.0, 0.235)),))
    for p, c in ((0, 'k'), (40e3, 'b'), (80e3, 'r')):
        st = sm.ramp(arm, {'right': p}, cable, protocol='pressure_under_load')
        b, pl = 1e3 * st.backbone, 1e3 * st.plate_positions
        ax.plot(b[:, 0], b[:, 2], c, lw=1.5, label=f'{p / 1e3:.0f} kPa')
        ax.plot(pl[:, 0], pl[:, 2], 'o', color=c, ms=3)
    ax.set(title='30 mm planar segment,\n0.67 N cable to the left', xlabel='x [mm]',
           ylabel='z [mm]', aspect='equal')
    ax.legend(fontsize=8)
    ax = fig.add_subplot(1, 3, 2)
    for name, c in (('four_segment_40mm', 'tab:blue'), ('four_segment_tapered', 'tab:red')):
        arm = sm.load_arm(name)
        for f in (0.0, 0.1, 0.2):
            p = {ch: 100e3 for ch in arm.channels if ch.endswith('right')}
            st = sm.ramp(arm, p, sm.Loads(tip_force=(-f, 0, 0)), protocol='load_at_pressure')
            if st.converged:
                b = 1e3 * st.backbone
                ax.plot(b[:, 0], b[:, 2], color=c, lw=1.2, alpha=1 - 2 * f,
                        label=f'{name.split("_")[-1]} {f:.1f} N')
    ax.set(title='four segments at 100 kPa,\nopposing tip load', xlabel='x [mm]',
           ylabel='z [mm]', aspect='equal')
    ax.legend(fontsize=6)
    ax = fig.add_subplot(1, 3, 3, projection='3d')
    arm = sm.load_arm('spatial_40mm')
    g = sm.Loads(tip_force=(0, 0, -0.29), gravity=(0, 0, -9.81))
    for k, (a, b) in enumerate(((90e3, 0), (60e3, 60e3), (0, 90e3))):
        st = sm.solve(arm, {'a1': a, 'a2': b}, g)
        bb = 1e3 * st.backbone
        ax.plot(bb[:, 0], bb[:, 1], bb[:, 2], lw=1.5, label=f'a1 {a / 1e3:.0f}, a2 '
                f'{b / 1e3:.0f} kPa')
    ax.set(title='40 mm spatial segment,\ngravity + 0.29 N tip load', xlabel='x', ylabel='y',
           zlabel='z [mm]')
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(OUT / 'arm_shapes.png', dpi=100)
    print(OUT / 'arm_shapes.png')
    bend_plane_figure()


def bend_plane_figure():
    """spatial_40mm: top view and bend direction along s, free against fixed plane."""
    arm = sm.load_arm('spatial_40mm')
    cases = ((({'a1': 100e3, 'a2': 20e3}), sm.Loads(gravity=(0, 0, -9.81)),
              'a1 100, a2 20 kPa, own weight', 'tab:blue'),
             (({'a1': 60e3, 'a5': 30e3}), sm.Loads(gravity=(0, 0, -9.81),
                                                  tip_force=(0, 0, -0.29)),
              'a1 60, a5 30 kPa, weight + 0.29 N', 'tab:red'),
             (({'a2': 100e3, 'a3': 40e3}), sm.Loads(gravity=(0, 0, -9.81),
                                                    tip_force=(0, 0, -0.29)),
              'a2 100, a3 40 kPa, weight + 0.29 N', 'tab:green'))
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for p, loads, label, c in cases:
        for plane, ls in (('free', '-'), ('fixed', '--')):
            st = sm.solve(arm, p, loads, bend_plane=plane)
            b = 1e3 * st.backbone
            ax.plot(b[:, 0], b[:, 1], ls, color=c, label=f'{label} ({plane})')
            d = st.node_bend_direction
            d = (d + (st.s_curvature < 0) * 3.141592653589793 + 3.1416) % 6.2832 - 3.1416
            bx.plot(1e3 * st.s, 57.29578 * d, ls, color=c)
    ax.set(title='top view of the backbone (solid free, dashed fixed)', xlabel='x [mm]',
           ylabel='y [mm]', aspect='equal')
    ax.legend(fontsize=6)
    bx.set(title='bend direction along the arm', xlabel='s [mm]', ylabel='direction [deg]')
    fig.tight_layout()
    fig.savefig(OUT / 'bend_plane.png', dpi=100)
    print(OUT / 'bend_plane.png')


if __name__ == '__main__':
    main()
