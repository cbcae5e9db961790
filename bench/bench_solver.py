#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Run time against error for softarm_model.solve (a benchmark, never a timed test).

For each scene the accuracy knobs (steps per segment, tolerance, method) are swept; each
setting reports median and p95 solve time, cold and warm-started, against the tip error and
the largest plate error relative to a converged reference of the same model (960 steps,
tol 1e-12).  In the same run: the paper's approach (fsolve on the discretized equations,
``fsolve_baseline.py``), the elastica anchor against elliptic integrals, and the growth of
cost with resolution and segment count.  Writes ``bench/out/solver.{md,json}`` and a
Pareto plot per scene.  Usage: ``python bench/bench_solver.py [--quick]``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fsolve_baseline import FsolveBaseline  # noqa: E402

import softarm_model as sm  # noqa: E402

OUT = Path(__file__).resolve().parent / 'out'
G = (0.0, 0.0, -9.81)
RIGHT4 = {f's{i}_right': 100e3 for i in range(1, 5)}
SCENES = {
    'planar_unloaded': ('planar_30mm', {'right': 80e3}, sm.Loads()),
    'planar_tip_load': ('planar_30mm', {'right': 80e3}, sm.Loads(tip_force=(-0.67, 0, 0))),
    'planar_cable': ('planar_30mm', {'right': 80e3},
                     sm.Loads(cables=(sm.Cable(0.67, (-0.30, 0.0, 0.235)),))),
    'two_segment_loaded': ('planar_two_segment', {'base_right': 80e3, 'tip_right': 80e3},
                           sm.Loads(tip_force=(-0.88, 0, 0))),
    'spatial_one_actuator': ('spatial_40mm', {'a1': 80e3},
                             sm.Loads(tip_force=(0, 0, -0.29), gravity=G)),
    'spatial_two_actuators': ('spatial_40mm', {'a1': 60e3, 'a5': 40e3},
                              sm.Loads(tip_force=(0, 0, -0.29), gravity=G)),
    'four_segment_tapered': ('four_segment_tapered', RIGHT4, sm.Loads(tip_force=(-0.3, 0, 0))),
}
#: Spatial scenes timed in both bend-plane modes side by side (free is the default).
PLANE_SCENES = {
    'spatial_one_actuator': SCENES['spatial_one_actuator'],
    'spatial_two_actuators': SCENES['spatial_two_actuators'],
    'spatial_dual_100_20': ('spatial_40mm', {'a1': 100e3, 'a2': 20e3}, sm.Loads(gravity=G)),
    'spatial_side_load': ('spatial_40mm', {'a1': 80e3}, sm.Loads(tip_force=(0, 0.01, 0))),
    'spatial_horizontal': ('spatial_40mm', {'a3': 60e3}, sm.Loads(gravity=(-9.81, 0, 0))),
}
DEFAULT = (sm.DEFAULT_STEPS, sm.DEFAULT_TOL)


def _perturbed(p: dict, i: int) -> dict:
    """Pressures nudged by +-50 Pa (sensor-noise scale) so warm solves are real solves."""
    return {k: v + (50.0 if i % 2 else -50.0) * (v > 0) for k, v in p.items()}


def _along_path(p: dict, i: int) -> dict:
    """Step ``i`` of a smooth pressure path (what the node and the replay see): each
    pressurized channel follows its own sine of 2 kPa amplitude, so steps are up to 84 Pa
    and their direction turns.  (Alternating between two nudged sets would flatter a
    warm-start predictor: the secant would return to the previous answer exactly.)"""
    return {k: v + 2000.0 * math.sin(2 * math.pi * i / (150.0 + 37.0 * j)) * (v > 0)
            for j, (k, v) in enumerate(p.items())}


def time_setting(arm, p, loads, steps, tol, method, n_cold, n_warm, **extra):
    """Median/p95 cold and warm times [us] and the state at the nominal inputs."""
    kw = dict(steps=steps, tol=tol, method=method, **extra)
    st = sm.solve(arm, p, loads, **kw)
    cold, warm = [], []
    for i in range(n_cold):
        t = time.perf_counter()
        sm.solve(arm, _perturbed(p, i), loads, **kw)
        cold.append(time.perf_counter() - t)
    prev = st
    for i in range(n_warm):
        t = time.perf_counter()
        nxt = sm.solve(arm, _along_path(p, i + 1), loads, start=prev, **kw)
        warm.append(time.perf_counter() - t)
        prev = nxt if nxt.converged else prev
    q = lambda v, k: float(np.percentile(np.asarray(v) * 1e6, k))  # noqa: E731
    return st, {'cold_median_us': q(cold, 50), 'cold_p95_us': q(cold, 95),
                'warm_median_us': q(warm, 50), 'warm_p95_us': q(warm, 95),
                'evaluations': st.evaluations}


def bench_scene(name, quick):
    arm_name, p, loads = SCENES[name]
    arm = sm.load_arm(arm_name)
    ref = sm.solve(arm, p, loads, steps=960, tol=1e-12)
    assert ref.converged, (name, ref.message)
    unloaded = loads.is_unloaded(arm.mass)
    methods = ['closed_form', 'constant_curvature', 'shooting'] if unloaded else ['shooting']
    auto = sm.solve(arm, p, loads).method
    if unloaded and auto not in methods:         # not structurally minimal: no closed form
        methods.remove('closed_form')
    steps_list = [6, 12, 18, 24, 48] if not quick else [6, 18, 48]
    tols = sorted({1e-4, 1e-6, sm.DEFAULT_TOL, 1e-10}, reverse=True)
    rows = []
    for method in methods:
        for steps in steps_list:
            for tol in tols:
                if method != 'shooting' and tol != DEFAULT[1]:
                    continue
                st, t = time_setting(arm, p, loads, steps, tol, method,
                                     10 if quick else 30, 50 if quick else 200)
                rows.append(dict(method=method, steps=steps, tol=tol, converged=st.converged,
                                 tip_error_mm=1e3 * float(np.linalg.norm(
                                     st.tip_position - ref.tip_position)),
                                 max_plate_error_mm=1e3 * float(np.max(np.linalg.norm(
                                     st.plate_positions - ref.plate_positions, axis=1))),
                                 default=(steps, tol) == DEFAULT and method == auto, **t))
    return arm, p, loads, ref, rows


def bench_baseline(arm, p, loads, ref, ours, quick):
    """fsolve on the discretized equations; our speed-up at equal (or better) tip error.

    The baseline solves the paper's fixed-bend-plane equations, so on spatial arms it is
    compared with our fixed-plane solve against the fixed-plane reference.
    """
    if not arm.planar:
        ref = sm.solve(arm, p, loads, steps=960, tol=1e-12, bend_plane='fixed')
        ours = []
        for steps in (6, 12, 18, 24, 48):
            st, t = time_setting(arm, p, loads, steps, sm.DEFAULT_TOL, 'shooting',
                                 10 if quick else 30, 20, bend_plane='fixed')
            ours.append(dict(converged=st.converged, tip_error_mm=1e3 * float(
                np.linalg.norm(st.tip_position - ref.tip_position)), **t))
    out = []
    for n in ([12, 24] if quick else [12, 24, 48]):
        base = FsolveBaseline(arm, n)
        t = time.perf_counter()
        tip, _pl, ok = base.solve(p, loads)
        dt = time.perf_counter() - t
        out.append(dict(sections=n, converged=bool(ok), time_ms=1e3 * dt,
                        tip_error_mm=1e3 * float(np.linalg.norm(tip - ref.tip_position))))
    good = [b for b in out if b['converged'] and b['tip_error_mm'] < 50]
    speedup = None
    if good:
        best = min(good, key=lambda b: b['tip_error_mm'])
        # Our cheapest cold setting at least as accurate as the baseline's best.
        cand = [r for r in ours if r['converged'] and r['tip_error_mm'] <= best['tip_error_mm']]
        if cand:
            r = min(cand, key=lambda r: r['cold_median_us'])
            speedup = dict(baseline_ms=best['time_ms'], baseline_tip_error_mm=best[
                'tip_error_mm'], ours_cold_us=r['cold_median_us'], ours_warm_us=r[
                'warm_median_us'], ours_tip_error_mm=r['tip_error_mm'],
                speedup_cold=best['time_ms'] * 1e3 / r['cold_median_us'],
                speedup_warm=best['time_ms'] * 1e3 / r['warm_median_us'])
    return out, speedup


def bench_bend_planes(quick):
    """Free against fixed bend plane at the defaults, same scenes, same run: time and tip.

    ``*_error_mm`` is each mode's tip error against its own converged reference (960 steps,
    tol 1e-12); ``free_vs_fixed_mm`` is how far the two models' tips are apart.
    """
    out = {}
    n_cold, n_warm = (10, 50) if quick else (40, 300)
    planes = ('fixed', 'free')
    kw = dict(steps=sm.DEFAULT_STEPS, tol=sm.DEFAULT_TOL, method='shooting')
    for name, (arm_name, p, loads) in PLANE_SCENES.items():
        arm = sm.load_arm(arm_name)
        # The two modes alternate sample by sample, so both see the same machine noise.
        cold = {m: [] for m in planes}
        warm = {m: [] for m in planes}
        prev = {m: sm.solve(arm, p, loads, bend_plane=m, **kw) for m in planes}
        for i in range(max(n_cold, n_warm)):
            for m in planes:
                if i < n_cold:
                    t = time.perf_counter()
                    sm.solve(arm, _perturbed(p, i), loads, bend_plane=m, **kw)
                    cold[m].append(time.perf_counter() - t)
                t = time.perf_counter()
                nxt = sm.solve(arm, _along_path(p, i + 1), loads, start=prev[m], bend_plane=m,
                               **kw)
                warm[m].append(time.perf_counter() - t)
                prev[m] = nxt if nxt.converged else prev[m]
        row = {}
        for m in planes:
            ref = sm.solve(arm, p, loads, steps=960, tol=1e-12, bend_plane=m)
            st = sm.solve(arm, p, loads, bend_plane=m, **kw)
            row[m] = dict(converged=bool(st.converged and ref.converged),
                          failure=None if st.converged else st.message,
                          cold_median_us=1e6 * float(np.median(cold[m])),
                          warm_median_us=1e6 * float(np.median(warm[m])),
                          error_mm=1e3 * float(np.linalg.norm(st.tip_position
                                                              - ref.tip_position)),
                          tip=ref.tip_position.tolist(),
                          theta_b_deg=math.degrees(float(ref.bend_direction[0])))
        if not row['fixed']['converged']:
            out[name] = row
            print(f"{name:24s} free {row['free']['warm_median_us']:.0f} us warm; fixed: "
                  f"{row['fixed']['failure']}", flush=True)
            continue
        f, x = row['free'], row['fixed']
        row['free_vs_fixed_mm'] = 1e3 * float(np.linalg.norm(np.subtract(f['tip'], x['tip'])))
        row['cold_ratio'] = f['cold_median_us'] / x['cold_median_us']
        row['warm_ratio'] = f['warm_median_us'] / x['warm_median_us']
        out[name] = row
        print(f"{name:24s} free/fixed time: cold {row['cold_ratio']:.2f}x "
              f"({f['cold_median_us']:.0f}/{x['cold_median_us']:.0f} us), warm "
              f"{row['warm_ratio']:.2f}x ({f['warm_median_us']:.0f}/{x['warm_median_us']:.0f}"
              f" us); tips apart {row['free_vs_fixed_mm']:.2f} mm; theta_b free "
              f"{f['theta_b_deg']:.1f} fixed {x['theta_b_deg']:.1f} deg", flush=True)
    return out


def bench_elastica():
    """Large-deflection cantilever (two linear actuators) against Bisshopp & Drucker."""
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc
    r, length, ei, alpha = 1e-4, 0.235, 0.05, 2.0
    arm = sm.load_arm({'name': 'elastica', 'actuator_law': {
        'type': 'linear_elastic', 'stiffness': ei / (2 * r * r)},
        'segments': [{'length': length, 'plates': 2, 'pair': {'width': 2 * r}}]})

    def f(th):
        k2 = (1 + math.sin(th)) / 2
        return ellipk(k2) - ellipkinc(math.asin(1 / math.sqrt(2 * k2)), k2) - math.sqrt(alpha)
    th = brentq(f, 1e-12, math.pi / 2 - 1e-12, xtol=1e-15)
    k2 = (1 + math.sin(th)) / 2
    dx = 1 - 2 / math.sqrt(alpha) * (ellipe(k2) - ellipeinc(math.asin(1 / math.sqrt(2 * k2)),
                                                             k2))
    exact = np.array([dx, 0, math.sqrt(2 * math.sin(th) / alpha)]) * length
    loads = sm.Loads(tip_force=(alpha * ei / length ** 2, 0, 0))
    rows = []
    for steps in (6, 12, 18, 24, 48):
        st, t = time_setting(arm, {}, loads, steps, sm.DEFAULT_TOL, 'shooting', 20, 100)
        rows.append(dict(steps=steps, tip_error_mm=1e3 * float(np.linalg.norm(
            st.tip_position - exact)), **t))
    return rows


def bench_scaling(quick):
    """Warm time against steps (planar loaded) and against segment count (planar chain)."""
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(-0.67, 0, 0))
    res = []
    for steps in (12, 24, 48, 96, 192):
        _st, t = time_setting(arm, {'right': 80e3}, loads, steps, sm.DEFAULT_TOL, 'shooting',
                              3, 30 if quick else 100)
        res.append(dict(steps=steps, warm_median_us=t['warm_median_us']))
    seg = []
    base = sm.load_arm('four_segment_40mm')
    for n in (1, 2, 3, 4):
        chain = sm.Arm(name=f'chain{n}', segments=base.segments[:n], law=base.law, planar=True)
        p = {f's{i}_right': 100e3 for i in range(1, n + 1)}
        _st, t = time_setting(chain, p, sm.Loads(tip_force=(-0.3, 0, 0)), sm.DEFAULT_STEPS,
                              sm.DEFAULT_TOL, 'shooting', 3, 30 if quick else 100)
        seg.append(dict(segments=n, warm_median_us=t['warm_median_us']))
    return res, seg


def slope(x, y):
    """Exponent of y ~ x^k (least squares in log-log)."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def pareto_plot(name, rows, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    for method in sorted({r['method'] for r in rows}):
        sel = [r for r in rows if r['method'] == method and r['converged']]
        for key, mk in (('warm_median_us', 'o'), ('cold_median_us', 'x')):
            ax.scatter([r[key] for r in sel], [max(r['tip_error_mm'], 1e-9) for r in sel],
                       marker=mk, label=f'{method} {key.split("_")[0]}')
    for r in rows:
        if r['default']:
            ax.scatter([r['warm_median_us']], [max(r['tip_error_mm'], 1e-9)], s=200,
                       facecolors='none', edgecolors='r', label='default (warm)')
    ax.axhline(0.1, color='gray', ls='--', lw=0.8)
    ax.set(xscale='log', yscale='log', xlabel='solve time [us]', ylabel='tip error [mm]',
           title=name)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='fewer repetitions and settings')
    ap.add_argument('--scenes', nargs='*', default=list(SCENES))
    ap.add_argument('--no-plots', action='store_true')
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    sm.solve(sm.load_arm('planar_30mm'), [0, 1e3], sm.Loads(tip_force=(0.1, 0, 0)))  # JIT warm
    report = {'machine': f'{platform.processor() or platform.machine()}, {os.cpu_count()} '
                         f'cores, Python {platform.python_version()}, numba '
                         f'{"on" if sm._kernels.jit.JIT_ENABLED else "off"}', 'scenes': {}}
    lines = ['# softarm_model solver benchmark', '', report['machine'], '']
    for name in args.scenes:
        arm, p, loads, ref, rows = bench_scene(name, args.quick)
        baseline, speed = bench_baseline(arm, p, loads, ref, rows, args.quick) \
            if not loads.is_unloaded(arm.mass) else ([], None)
        report['scenes'][name] = dict(rows=rows, fsolve=baseline, speedup=speed)
        d = [r for r in rows if r['default']]
        lines += [f'## {name}', '', '| method | steps | tol [N] | tip err [mm] | plate err [mm] '
                  '| cold med/p95 [us] | warm med/p95 [us] | evals |', '|' + '---|' * 8]
        for r in rows:
            mark = ' **(default)**' if r['default'] else ''
            lines.append(f"| {r['method']}{mark} | {r['steps']} | {r['tol']:g} | "
                         f"{r['tip_error_mm']:.2e} | {r['max_plate_error_mm']:.2e} | "
                         f"{r['cold_median_us']:.0f}/{r['cold_p95_us']:.0f} | "
                         f"{r['warm_median_us']:.0f}/{r['warm_p95_us']:.0f} | "
                         f"{r['evaluations']} |")
        if baseline:
            lines += ['', 'fsolve baseline (paper approach): ' + '; '.join(
                f"{b['sections']} sections: {b['time_ms']:.0f} ms, tip err "
                f"{b['tip_error_mm']:.3g} mm{'' if b['converged'] else ' (NOT converged)'}"
                for b in baseline)]
            if speed:
                lines.append(f"speed-up at equal tip error: {speed['speedup_cold']:.0f}x cold, "
                             f"{speed['speedup_warm']:.0f}x warm")
        lines.append('')
        for r in d:
            print(f"{name:24s} default: tip err {r['tip_error_mm']:.2e} mm, warm median "
                  f"{r['warm_median_us']:.0f} us (p95 {r['warm_p95_us']:.0f}), cold median "
                  f"{r['cold_median_us']:.0f} us" + (f", fsolve speed-up "
                  f"{speed['speedup_cold']:.0f}x cold / {speed['speedup_warm']:.0f}x warm"
                  if speed else ''), flush=True)
        if not args.no_plots:
            pareto_plot(name, rows, OUT / f'pareto_{name}.png')
    planes = bench_bend_planes(args.quick)
    report['bend_planes'] = planes
    lines += ['## bend plane: free (default) against fixed (the paper), defaults', '',
              '| scene | cold free/fixed [us] | ratio | warm free/fixed [us] | ratio | '
              'tip err free/fixed [mm] | free vs fixed tip [mm] | theta_b free/fixed [deg] |',
              '|' + '---|' * 8]
    for name, r in planes.items():
        f, x = r['free'], r['fixed']
        if not x['converged']:
            lines.append(f"| {name} | {f['cold_median_us']:.0f}/- | - | "
                         f"{f['warm_median_us']:.0f}/- | - | {f['error_mm']:.1e}/- | fixed "
                         f"fails: {x['failure'].split(' (')[0]} | {f['theta_b_deg']:.1f}/- |")
            continue
        lines.append(f"| {name} | {f['cold_median_us']:.0f}/{x['cold_median_us']:.0f} | "
                     f"{r['cold_ratio']:.2f} | {f['warm_median_us']:.0f}/"
                     f"{x['warm_median_us']:.0f} | {r['warm_ratio']:.2f} | "
                     f"{f['error_mm']:.1e}/{x['error_mm']:.1e} | {r['free_vs_fixed_mm']:.2f} | "
                     f"{f['theta_b_deg']:.1f}/{x['theta_b_deg']:.1f} |")
    lines.append('')
    el = bench_elastica()
    res, seg = bench_scaling(args.quick)
    report.update(elastica=el, scaling_steps=res, scaling_segments=seg,
                  exponent_steps=slope([r['steps'] for r in res[1:]],
                                       [r['warm_median_us'] for r in res[1:]]),
                  exponent_segments=slope([r['segments'] for r in seg],
                                          [r['warm_median_us'] for r in seg]))
    lines += ['## elastica anchor (alpha = 2, linear actuators)', '',
              '| steps | tip err [mm] | cold [us] | warm [us] |', '|---|---|---|---|']
    lines += [f"| {r['steps']} | {r['tip_error_mm']:.2e} | {r['cold_median_us']:.0f} | "
              f"{r['warm_median_us']:.0f} |" for r in el]
    lines += ['', '## cost growth', '',
              f"warm time ~ steps^{report['exponent_steps']:.2f}: " + ', '.join(
                  f"{r['steps']}: {r['warm_median_us']:.0f} us" for r in res),
              f"warm time ~ segments^{report['exponent_segments']:.2f}: " + ', '.join(
                  f"{r['segments']}: {r['warm_median_us']:.0f} us" for r in seg), '']
    (OUT / 'solver.md').write_text('\n'.join(lines))
    import docs_page
    docs_page.write('solver', 'bench_solver.py', lines[4:])
    (OUT / 'solver.json').write_text(json.dumps(report, indent=1))
    print(f"elastica (default steps): tip err {el[2]['tip_error_mm']:.2e} mm, warm "
          f"{el[2]['warm_median_us']:.0f} us")
    print(f"cost ~ steps^{report['exponent_steps']:.2f}, ~ segments^"
          f"{report['exponent_segments']:.2f}")
    print(f'wrote {OUT}/solver.md, solver.json and pareto_*.png')


if __name__ == '__main__':
    main()
