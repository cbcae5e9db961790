# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""``softarm-design``: Section 5's analyses from the command line (PNG + CSV/JSON).

Sub-commands: ``workspace`` (Fig. 12 regions), ``tip-paths`` (Fig. 11a-c), ``capacity``
(Fig. 11d for a family of widths), ``compare`` (constant vs tapered, Fig. 12a/b),
``inverse`` (pressures for a CSV of target tips, tracked in file order).
"""
from __future__ import annotations

import argparse
import csv
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

from .. import analysis as an
from ..design import load_arm
from ..errors import InputError
from ..statics import solve
from . import common as cli


def _newtons(text):
    try:
        v = float(text)
    except ValueError:
        v = float('nan')
    if not (np.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f'must be a finite load >= 0 N, got {text!r}')
    return v


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _bar(total, desc):
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - plotting extra not installed
        return None
    return tqdm(total=total, desc=desc, unit='solve', leave=False, file=sys.stderr)


def cmd_workspace(args, out: Path) -> dict:
    arm = load_arm(args.arm)
    bar = _bar(args.n, 'workspace')
    t = time.perf_counter()
    ws = an.workspace(arm, n=args.n, seed=args.seed, processes=args.processes,
                      progress=(lambda k: bar.update(k - bar.n)) if bar else None)
    dt = time.perf_counter() - t
    if bar:
        bar.close()
    plane = ws.tips[ws.converged][:, [0, 2]] if arm.planar else ws.tips[ws.converged][:, :2]
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(plane[:, 0], plane[:, 1], '.', ms=1, alpha=0.4)
    for e in ws.boundary:
        ax.plot(e[:, 0], e[:, 1], 'k-', lw=0.6)
    ax.set(aspect='equal', title=f'{arm.name}: unloaded workspace ({args.n} sets)',
           xlabel='x [m]', ylabel='z [m]' if arm.planar else 'y [m]')
    fig.savefig(out / f'workspace_{arm.name}.png', dpi=110)
    plt.close(fig)
    np.savetxt(out / f'workspace_{arm.name}.csv', ws.tips, delimiter=',', header='x,y,z')
    return dict(arm=arm.name, sets=args.n, converged=int(ws.converged.sum()),
                region_area_m2=ws.region_area, hull_area_m2=ws.hull_area, seconds=dt,
                per_solve_us=1e6 * dt / args.n, processes=args.processes)


def cmd_tip_paths(args, out: Path) -> dict:
    arm = load_arm(args.arm)
    an._planar_only(arm, 'tip-paths')
    ch = args.channel or arm.channels[-1]
    if ch not in arm.channels:
        raise InputError(f'--channel {ch!r}; arm {arm.name!r} has channels {list(arm.channels)}')
    if not args.loads:
        raise InputError('--loads needs at least one load in N')
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(13, 4.5))
    free = an.pressure_tip_path(arm, ch)
    tips = np.array([s.tip_position for s in free])
    flat = np.array([an.inextensible_tip(s) for s in free])
    axs[0].plot(tips[:, 0], tips[:, 2], 'b.-', label='with stretch (model)')
    axs[0].plot(flat[:, 0], flat[:, 2], 'k.--', label='stretch neglected')
    axs[0].set(title='(a) unloaded tip path', aspect='equal')
    sign = np.sign(tips[-1, 0]) or 1.0
    rows = [dict(kind='unloaded', p_kpa=s.pressures.max() / 1e3, x=t[0], z=t[2])
            for s, t in zip(free, tips)]
    for f in args.loads:
        for opp, style in ((True, 'r'), (False, 'g')):
            path = an.pressure_tip_path(arm, ch, loads=an.follower_load(f, opp, sign))
            t = np.array([s.tip_position for s in path if s.converged])
            if len(t):
                axs[1].plot(t[:, 0], t[:, 2], style + '.-', ms=3,
                            label=f"{'opposing' if opp else 'assisting'} {f:g} N")
                rows += [dict(kind='opposing' if opp else 'assisting', load_n=f, x=a[0],
                              z=a[2]) for a in t]
    axs[1].set(title='(b) loaded tip paths', aspect='equal')
    p_max = arm.law.p_max
    for f in np.linspace(0, args.loads[-1] * 2, 6):
        st = solve(arm, {ch: p_max}, an.follower_load(f, True, sign))
        if st.converged:
            axs[2].plot(st.backbone[:, 0], st.backbone[:, 2], lw=1, label=f'{f:.2f} N')
    axs[2].set(title=f'(c) opposing loads at {p_max / 1e3:.0f} kPa', aspect='equal')
    for ax in axs:
        ax.set(xlabel='x [m]', ylabel='z [m]')
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out / f'tip_paths_{arm.name}.png', dpi=110)
    plt.close(fig)
    _csv(out / f'tip_paths_{arm.name}.csv', rows)
    return dict(arm=arm.name, channel=ch, points=len(rows))


def cmd_capacity(args, out: Path) -> dict:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    res = {}
    for name in args.arms:
        arm = load_arm(name)
        ch = arm.channels[-1]
        rc = an.reach_capacity(arm, ch)
        ax.plot(rc.s, rc.load, '-', label=name)
        # The paper's load capacity: the largest load the followed branch carries.
        res[name] = dict(branch_capacity_n=rc.capacity, branch_end=rc.end,
                         s_max_m=float(rc.s.max()),
                         reach_at_m={f'{f:g}N': rc.reach_for(f) for f in args.at})
    ax.set(xlabel='S: arc length along the tip path from the centerline end [m]',
           ylabel='max opposing load [N]', title='load capacity along the reach (Fig. 11d)')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / 'capacity.png', dpi=110)
    plt.close(fig)
    return res


def cmd_compare(args, out: Path) -> dict:
    plt = _plt()
    fig, axs = plt.subplots(1, len(args.arms), figsize=(5.5 * len(args.arms), 5))
    res = {}
    for ax, name in zip(np.atleast_1d(axs), args.arms):
        arm = load_arm(name)
        an._planar_only(arm, 'compare')
        ws = an.workspace(arm, n=args.n, processes=args.processes)
        plane = ws.tips[ws.converged][:, [0, 2]]
        ax.plot(plane[:, 0], plane[:, 1], '.', ms=1, color='0.75')
        row: dict = {}
        for side, sign in (('right', 1.0), ('left', -1.0)):
            p = {c: arm.law.p_max for c in arm.channels if c.endswith(side)}
            cap = an.capacity(arm, p, lambda f: an.follower_load(f, True, sign),
                              f_max=5.0, n=50)
            row[f'branch_capacity_{side}_n'] = cap.branch_capacity
            row[f'branch_end_{side}'] = cap.end
            for f in args.loads:
                st = solve(arm, p, an.follower_load(f, True, sign))
                if st.converged:
                    ax.plot(st.backbone[:, 0], st.backbone[:, 2], lw=1)
                    ax.annotate(f'{f:g} N', st.tip_position[[0, 2]], fontsize=6)
        ax.set(aspect='equal', title=f'{name}', xlabel='x [m]', ylabel='z [m]')
        res[name] = dict(region_area_m2=ws.region_area, hull_area_m2=ws.hull_area, **row)
    fig.tight_layout()
    fig.savefig(out / 'compare.png', dpi=110)
    plt.close(fig)
    return res


#: The targets CSV's header: tip coordinates in metres (``x_m,y_m,z_m`` is the same).
TARGET_COLUMNS = ('x', 'y', 'z')
#: A target farther than this [m] from the base is not a tip target (arms are < 2 m).
TARGET_RANGE_M = 100.0
_NUMBER = re.compile(r'[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?')


def _targets(path: Path) -> np.ndarray:
    """(n, 3) target tips [m] from a CSV with the header ``x,y,z`` (or ``x_m,y_m,z_m``).

    Read by :mod:`csv` (a UTF-8 byte-order mark is accepted); a row that is not three
    plain decimal numbers within :data:`TARGET_RANGE_M` is an :class:`InputError` naming
    its line: no row is dropped.
    """
    try:
        with open(path, newline='', encoding='utf-8-sig') as f:
            reader = csv.reader(f)
            header = next(reader, None)
            names = [c.strip().lower() for c in header or ()]
            if names not in (list(TARGET_COLUMNS), [f'{c}_m' for c in TARGET_COLUMNS]):
                raise InputError(f'{path}: line 1 must be the header x,y,z (metres), got '
                                 f'{",".join(header) if header else "nothing"!r}')
            out = []
            for row in reader:
                if not any(c.strip() for c in row):
                    continue                        # a blank line holds no target
                cells = [c.strip() for c in row]
                if len(cells) != 3 or not all(_NUMBER.fullmatch(c) for c in cells):
                    raise InputError(f'{path}: line {reader.line_num}: expected 3 numbers '
                                     f'x,y,z [m], got {",".join(row)!r}')
                v = [float(c) for c in cells]
                if not all(abs(x) <= TARGET_RANGE_M for x in v):
                    raise InputError(f'{path}: line {reader.line_num}: a tip target within '
                                     f'{TARGET_RANGE_M:g} m of the base, got {v}')
                out.append(v)
    except OSError as err:
        raise InputError(f'cannot read targets {path}: {err.strerror or err}') from err
    except UnicodeDecodeError as err:
        raise InputError(f'{path}: not a UTF-8 CSV ({err.reason} at byte {err.start})') from err
    except csv.Error as err:
        raise InputError(f'{path}: not a CSV: {err}') from err
    if not out:
        raise InputError(f'{path}: no target rows after the header')
    return np.array(out, float)


def cmd_inverse(args, out: Path) -> dict:
    from ..inverse import inverse
    from ..yamlio import load_scene
    arm = load_arm(args.arm)
    loads = load_scene(args.scene) if args.scene else None
    targets = _targets(args.targets)
    rows, prev = [], None
    for t in targets:
        r = inverse(arm, t, loads, channels=args.channels, start=prev)
        prev = r if r.reachable else None              # track while on the path
        rows.append(dict(x_m=t[0], y_m=t[1], z_m=t[2], tip_error_m=r.tip_error,
                         reachable=int(r.reachable), time_s=r.time_s, starts=r.starts,
                         **{f'p_{c}_pa': v for c, v in zip(arm.channels, r.pressures)}))
    _csv(out / 'inverse.csv', rows)
    times = np.array([r['time_s'] for r in rows])
    return dict(arm=arm.name, targets=len(rows),
                reachable=int(sum(r['reachable'] for r in rows)),
                max_tip_error_reachable_m=max((r['tip_error_m'] for r in rows
                                               if r['reachable']), default=float('nan')),
                median_time_ms=1e3 * float(np.median(times)),
                first_time_ms=1e3 * float(times[0]), csv=str(args.out / 'inverse.csv'))


def _csv(path, rows):
    keys = sorted({k for r in rows for k in r})
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, keys)
        w.writeheader()
        w.writerows(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='softarm-design', description=__doc__.split('\n')[0])
    ap.add_argument('--out', type=Path, default=Path('design_out'),
                    help='output folder, written whole at the end or not at all')
    cli.add_force(ap)
    ap.add_argument('--debug', action='store_true', help='show tracebacks of errors')
    sub = ap.add_subparsers(dest='cmd', required=True)
    w = sub.add_parser('workspace', help='unloaded workspace by random pressures (Fig. 12)')
    w.add_argument('--arm', default='four_segment_tapered')
    w.add_argument('--n', type=cli.int_in(10, 10 ** 7), default=10000,
                   help='random pressure sets (>= 10: the region needs points)')
    w.add_argument('--seed', type=cli.int_in(0, 2 ** 63 - 1), default=0)
    w.add_argument('--processes', type=cli.int_in(1, 1024), default=None,
                   help='default: all cores')
    t = sub.add_parser('tip-paths', help='pressure sweeps, assisting/opposing loads (Fig. 11a-c)')
    t.add_argument('--arm', default='planar_30mm')
    t.add_argument('--channel')
    t.add_argument('--loads', nargs='*', type=_newtons, default=[0.2, 0.4])
    c = sub.add_parser('capacity', help='load capacity along the reach (Fig. 11d)')
    c.add_argument('--arms', nargs='*', default=[f'planar_{w}mm' for w in (20, 30, 40, 50, 60)])
    c.add_argument('--at', nargs='*', type=_newtons, default=[0.5])
    m = sub.add_parser('compare', help='constant vs tapered arms (Fig. 12a/b)')
    m.add_argument('--arms', nargs='*', default=['four_segment_40mm', 'four_segment_tapered'])
    m.add_argument('--n', type=cli.int_in(10, 10 ** 7), default=10000)
    m.add_argument('--loads', nargs='*', type=_newtons, default=[0.1, 0.3, 0.5])
    m.add_argument('--processes', type=cli.int_in(1, 1024), default=None)
    v = sub.add_parser('inverse', help='pressures for target tips (CSV x_m,y_m,z_m)')
    v.add_argument('--arm', required=True)
    v.add_argument('--targets', type=Path, required=True, help='CSV of target tips [m]')
    v.add_argument('--scene', type=Path, help='loads YAML (gravity, cables, tip force)')
    v.add_argument('--channels', nargs='*', default=None, help='channels to vary')
    return cli.run('softarm-design', _run, ap.parse_args(argv))


def _run(args) -> int:
    cmds = {'workspace': cmd_workspace, 'tip-paths': cmd_tip_paths, 'capacity': cmd_capacity,
            'compare': cmd_compare, 'inverse': cmd_inverse}
    with cli.output_folder(args.out, args.force) as tmp:
        res = cli.json_safe(cmds[args.cmd](args, tmp))
        (tmp / f'{args.cmd}.json').write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
