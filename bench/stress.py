#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Numerical stability: a seeded random stress run of softarm_model.solve.

Scenes span widths 15-80 mm, 1-4 segments, planar and spatial arms, pressures 0..P_max per
channel (exactly 0 and exactly P_max included), tip loads from 0 to beyond capacity in all
in-plane directions, gravity on/off in any mounting, near-straight spatial bends,
compressive axial loads on unpressurized upright arms.  Every solve must end converged
(finite, residual <= tol) or with a typed failure; anything else is a bug.  Also: tip paths
along fine pressure and load ramps (jumps only at flagged bifurcations) and warm-vs-cold
agreement.  Usage: ``python bench/stress.py [--n 10000] [--seed 0] [--jobs 2] [--no-confirm]``.
"""
from __future__ import annotations

import argparse
import collections
import json
import math
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

import softarm_model as sm

OUT = Path(__file__).resolve().parent / 'out'
P_MAX = 100e3


def random_arm(rng) -> sm.Arm:
    """A random planar (1-4 segments) or spatial (1-2 segments, 3-8 actuators) arm."""
    spatial = rng.random() < 0.4
    n_seg = int(rng.integers(1, 3 if spatial else 5))
    segs = []
    for k in range(n_seg):
        w = rng.uniform(0.015, 0.080)
        seg = {'length': float(rng.uniform(0.08, 0.25)), 'plates': int(rng.integers(3, 8)),
               'mass': float(rng.choice([0.0, rng.uniform(0.01, 0.08)]))}
        if spatial:
            n = int(rng.integers(3, 9))
            seg['ring'] = {'radius': w / 2, 'count': n, 'channels': [f's{k}a{i}' for i in
                                                                      range(n)]}
        else:
            seg['pair'] = {'width': w, 'y': [0.0035, -0.0035],
                           'channels': [f's{k}l', f's{k}r']}
        segs.append(seg)
    return sm.load_arm({'name': 'stress', 'planar': not spatial, 'segments': segs})


def random_scene(rng, arm: sm.Arm):
    """(kind, pressures, loads) drawn from the stress families."""
    n = len(arm.channels)
    kind = rng.choice(['random', 'random', 'extreme', 'near_straight', 'axial_compression',
                       'beyond_capacity', 'side_load', 'horizontal_mount', 'tip_torque'])
    p = rng.uniform(0, P_MAX, n) * (rng.random(n) < 0.5)
    if kind == 'extreme':
        p = rng.choice([0.0, P_MAX], n)
    elif kind == 'near_straight':
        p = rng.uniform(0, 2e3, n) if not arm.planar else rng.uniform(0, 1e3, n)
    elif kind == 'axial_compression':
        p = np.zeros(n)
    mag = {'random': rng.uniform(0, 1.0), 'extreme': rng.uniform(0, 1.0),
           'near_straight': rng.uniform(0, 0.3), 'axial_compression': rng.uniform(0, 3.0),
           'beyond_capacity': rng.uniform(1.0, 20.0), 'side_load': rng.uniform(0, 0.5),
           'horizontal_mount': rng.uniform(0, 0.2), 'tip_torque': rng.uniform(0, 0.3)}[kind]
    if kind in ('side_load', 'horizontal_mount', 'tip_torque'):
        # Loads out of any bend plane: a side force (out of plane for planar arms too), a
        # base mounted sideways (gravity in the cross-section plane), a tip torque with an
        # axial (twisting) part.
        a = rng.uniform(0, 2 * math.pi)
        side = np.array([math.cos(a), math.sin(a), 0.0])
        if kind == 'side_load':
            return str(kind), p, sm.Loads(tip_force=tuple(mag * side))
        if kind == 'horizontal_mount':
            return str(kind), p, sm.Loads(gravity=tuple(9.81 * side),
                                          tip_force=tuple(mag * side))
        q = rng.normal(size=3)
        q *= rng.uniform(0, 0.02) / np.linalg.norm(q)
        return str(kind), p, sm.Loads(tip_moment=tuple(q), tip_force=tuple(mag * side))
    if kind == 'axial_compression':
        d = np.array([0.0, 0.0, -1.0])
    elif arm.planar:
        a = rng.uniform(0, 2 * math.pi)
        d = np.array([math.cos(a), 0.0, math.sin(a)])
    else:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
    g = None
    if rng.random() < 0.5:
        gd = rng.normal(size=3)
        g = tuple(9.81 * gd / np.linalg.norm(gd)) if kind != 'axial_compression' else (
            0.0, 0.0, -9.81)
    return str(kind), p, sm.Loads(tip_force=tuple(mag * d), gravity=g)


def one(args):
    """Solve one scene ``(seed[, confirm])``; returns a record (never raises).  With
    ``confirm`` (default) a failure is re-tried along two loading protocols."""
    seed, confirm = (args[0], args[1] if len(args) > 1 else True)
    rng = np.random.default_rng(seed)
    arm = random_arm(rng)
    kind, p, loads = random_scene(rng, arm)
    t = time.perf_counter()
    try:
        st = sm.solve(arm, p, loads)
    except sm.InputError as err:
        return dict(seed=seed, kind=kind, outcome='input_error', reason=str(err), time=0.0)
    except Exception as err:  # noqa: B902 - an untyped exception is what we hunt for
        return dict(seed=seed, kind=kind, outcome='BUG', reason=repr(err), time=0.0)
    dt = time.perf_counter() - t
    rec = dict(seed=seed, kind=kind, time=dt, planar=arm.planar, segments=len(arm.segments),
               evaluations=st.evaluations, method=st.method)
    if st.converged:
        finite = all(np.all(np.isfinite(a)) for a in (st.backbone, st.rotations, st.stretch,
                                                     st.s_curvature))
        ok = finite and st.residual <= sm.DEFAULT_TOL
        rec.update(outcome='converged' if ok else 'BUG', residual=st.residual,
                   in_domain=bool(st.validity.in_domain),
                   reason='' if ok else 'non-finite or residual above tol')
    else:
        rec.update(outcome='failed', reason=st.status.reason,
                   confirmed=confirm_failure(arm, p, loads) if confirm else None)
    return rec


def confirm_failure(arm, p, loads) -> bool:
    """Is a failure a real absence of a stable equilibrium?  The solve followed the load at
    the pressures, snapping where the branch lost its stability; try two more paths: both
    loading protocols in 50 fixed steps at twice the resolution, each step warm from the
    last state (snapping as the solve does).  True if neither ends at a stable
    equilibrium."""
    for protocol in ('pressure_under_load', 'load_at_pressure'):
        try:
            st = sm.ramp(arm, p, loads, protocol=protocol, n=50, steps=2 * sm.DEFAULT_STEPS)
        except sm.InputError:
            continue
        if st.converged and st.residual <= sm.DEFAULT_TOL and st.stable is not False:
            return False
    return True


def ramps(n_ramps: int, seed: int):
    """Tip paths along fine pressure and load ramps: jumps, and warm vs cold agreement."""
    rng = np.random.default_rng(seed + 99)
    out = []
    for r in range(n_ramps):
        arm = sm.load_arm(rng.choice(['planar_20mm', 'planar_30mm', 'planar_60mm',
                                      'spatial_40mm', 'planar_two_segment']))
        ch = arm.channels[1] if arm.planar else 'a1'
        if r % 2:
            seq_p = [{ch: v} for v in np.linspace(0, P_MAX, 201)]
            seq_l = sm.Loads(tip_force=(-0.5, 0, 0) if arm.planar else (0, 0, -0.3))
            st = sm.solve_sequence(arm, seq_p, seq_l)
            cold = [sm.solve(arm, q, seq_l) for q in seq_p[::20]]
        else:
            loads = [sm.Loads(tip_force=(-f, 0, 0)) for f in np.linspace(0, 1.5, 201)]
            st = sm.solve_sequence(arm, [{ch: 80e3}] * 201, loads)
            cold = [sm.solve(arm, {ch: 80e3}, ld) for ld in loads[::20]]
        ok = [s for s in st if s.converged]
        tips = np.array([s.tip_position for s in ok])
        steps = np.linalg.norm(np.diff(tips, axis=0), axis=1) if len(tips) > 1 else np.zeros(1)
        med = float(np.median(steps)) if steps.size else 0.0
        big = np.flatnonzero(steps > 10 * max(med, 1e-6))
        jumps = len(big)
        lost = [x.snapped for x in ok]
        # A jump belongs to a flagged branch change within two steps (a fold steepens the
        # path just before the snap); an unflagged one is refined 50x to tell a steep but
        # continuous path from a real discontinuity.
        flagged = sum(any(lost[max(0, k - 1):k + 4]) for k in big)
        steep = 0
        for k in big:
            if any(lost[max(0, k - 1):k + 4]):
                continue
            a, b = ok[k], ok[k + 1]
            fa = np.array(a.pressures) if r % 2 else None
            sub = np.linspace(0.0, 1.0, 51)
            if r % 2:
                seq = sm.solve_sequence(arm, [fa + f * (b.pressures - fa) for f in sub],
                                        seq_l, start=a)
            else:
                i0 = [s_ is a for s_ in st].index(True)
                la, lb = loads[i0].tip_force[0], loads[i0 + 1].tip_force[0]
                seq = sm.solve_sequence(arm, [a.pressures] * 51, [sm.Loads(
                    tip_force=(la + f * (lb - la), 0, 0)) for f in sub], start=a)
            sub_tips = np.array([x.tip_position for x in seq if x.converged])
            fine = np.linalg.norm(np.diff(sub_tips, axis=0), axis=1).max(initial=0.0)
            steep += int(fine < 0.25 * steps[k] and len(sub_tips) == 51)
        diffs = [np.linalg.norm(a.tip_position - b.tip_position) for a, b in
                 zip(st[::20], cold) if a.converged and b.converged]
        out.append(dict(arm=arm.name, kind='pressure' if r % 2 else 'load',
                        converged=int(sum(s.converged for s in st)), steps=len(st),
                        jumps=jumps, flagged_jumps=int(flagged), steep_continuous=steep,
                        max_step_mm=1e3 * float(steps.max(initial=0)),
                        median_step_mm=1e3 * med,
                        warm_cold_max_mm=1e3 * float(max(diffs, default=0.0)),
                        warm_cold_same_branch=int(sum(d < 1e-4 for d in diffs)),
                        compared=len(diffs)))
    return out


def far_warm_starts(seed: int, n: int = 200):
    """Warm starts from a far-away state still converge (or fail typed)."""
    rng = np.random.default_rng(seed + 7)
    arm = sm.load_arm('planar_30mm')
    far = sm.solve(arm, {'left': 100e3}, sm.Loads(tip_force=(0.8, 0, 0)))
    res = collections.Counter()
    for _ in range(n):
        p = {'right': rng.uniform(0, P_MAX)}
        ld = sm.Loads(tip_force=(-rng.uniform(0, 1.0), 0, 0))
        st = sm.solve(arm, p, ld, start=far)
        res[st.status.reason] += 1
    return dict(res)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--n', type=int, default=10000)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--jobs', type=int, default=2)
    ap.add_argument('--ramps', type=int, default=20)
    ap.add_argument('--no-confirm', action='store_true',
                    help='do not re-try failures along the two loading protocols (each costs '
                         'two 50-step ramps, 3-11 s: most of the run)')
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    sm.solve(sm.load_arm('planar_30mm'), [0, 1e3], sm.Loads(tip_force=(0.1, 0, 0)))
    t0 = time.perf_counter()
    seeds = [(args.seed * 1_000_003 + i, not args.no_confirm) for i in range(args.n)]
    with mp.Pool(args.jobs) as pool:
        recs = pool.map(one, seeds, chunksize=50)
    wall = time.perf_counter() - t0
    outcomes = collections.Counter(r['outcome'] for r in recs)
    reasons = collections.Counter(r['reason'] for r in recs if r['outcome'] == 'failed')
    missed = [r for r in recs if r['outcome'] == 'failed' and r['confirmed'] is False]
    conv = [r for r in recs if r['outcome'] == 'converged']
    by_kind = {k: dict(collections.Counter(r['outcome'] for r in recs if r['kind'] == k))
               for k in sorted({r['kind'] for r in recs})}
    times = np.array([r['time'] for r in recs])
    worst = max(recs, key=lambda r: r['time'])
    summary = dict(
        scenes=len(recs), wall_s=wall, outcomes=dict(outcomes), failure_reasons=dict(reasons),
        by_kind=by_kind, convergence_rate=outcomes['converged'] / len(recs),
        converged_in_domain=sum(r.get('in_domain', False) for r in conv),
        converged_out_of_domain=sum(not r.get('in_domain', True) for r in conv),
        max_residual_converged=max((r['residual'] for r in conv), default=0.0),
        median_time_ms=1e3 * float(np.median(times)),
        p99_time_ms=1e3 * float(np.percentile(times, 99)),
        worst_time_ms=1e3 * worst['time'], worst_seed=worst['seed'],
        max_evaluations=max((r.get('evaluations', 0) for r in recs), default=0),
        failures_confirmed=sum(r['outcome'] == 'failed' and bool(r['confirmed'])
                               for r in recs),
        failures_missed=len(missed), missed=missed[:20],
        bugs=[r for r in recs if r['outcome'] == 'BUG'][:20])
    summary['ramps'] = ramps(args.ramps, args.seed)
    summary['far_warm_starts'] = far_warm_starts(args.seed)
    (OUT / 'stress.json').write_text(json.dumps(summary, indent=1, default=float))
    print(f"{summary['scenes']} scenes in {wall:.1f} s ({args.jobs} processes): "
          f"{dict(outcomes)}")
    print(f"convergence rate {100 * summary['convergence_rate']:.2f} %; failures by reason "
          f"{dict(reasons)}")
    print(f"by family: {by_kind}")
    print(f"failures confirmed as a real loss of equilibrium (no protocol at 2x resolution "
          f"finds one): {summary['failures_confirmed']}; folds on the load path with an "
          f"equilibrium on another branch (a fixed-step ramp snaps to it): "
          f"{summary['failures_missed']}")
    print(f"converged in domain {summary['converged_in_domain']}, out of domain "
          f"{summary['converged_out_of_domain']}; max residual "
          f"{summary['max_residual_converged']:.2e} N")
    print(f"time per solve: median {summary['median_time_ms']:.2f} ms, p99 "
          f"{summary['p99_time_ms']:.1f} ms, worst {summary['worst_time_ms']:.0f} ms (seed "
          f"{summary['worst_seed']}), max evaluations {summary['max_evaluations']}")
    rj = summary['ramps']
    print(f"ramps: {len(rj)} x 201 steps, {sum(r['jumps'] for r in rj)} jumps (> 10x median "
          f"step) in {sum(r['jumps'] > 0 for r in rj)} ramps, "
          f"{sum(r['flagged_jumps'] for r in rj)} of them flagged as branch changes, "
          f"{sum(r['steep_continuous'] for r in rj)} steep but continuous on refinement; "
          f"warm vs cold same branch "
          f"{sum(r['warm_cold_same_branch'] for r in rj)}/{sum(r['compared'] for r in rj)}")
    print(f"far warm starts: {summary['far_warm_starts']}")
    print(f"bugs: {len(summary['bugs'])}  (details in {OUT / 'stress.json'})")
    return 1 if summary['bugs'] else 0


if __name__ == '__main__':
    raise SystemExit(main())
