#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Estimation from partial measurements on a synthetic log (the filter against the truth).

Spatial arm at fixed pressures under its weight, 60 s: an unknown tip force steps every
5 s to a new random one (0 to 0.3 N, random direction); the tip position is measured at
10 Hz with 0.3 mm noise.  ``sm.LoadFilter`` (unknown ``tip_force``) runs over it.
Reported: the RMS force error over the settled parts (from 1 s after each step), the
whole-length shape error (every plate, fused state against the true one) against the
open-loop model's (the known loads only), NEES/NIS-style coverage (the fraction of
instants whose true force lies inside the 95 % ellipsoid), and the median update time
against a plain warm solve and a warm solve with sensitivities, in the same run.  Then:
pressure offsets (+-2 kPa, no load) from tip positions alone, and an IMU on plate 3
instead of the tip marker (what is observable).
Writes ``bench/out/estimation.json``.  Usage: ``python bench/bench_estimation.py``.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import chi2

import softarm_model as sm

G = (0.0, 0.0, -9.81)
OUT = Path(__file__).resolve().parent / 'out'
ARM, P = 'spatial_40mm', {'a1': 50e3, 'a3': 20e3, 'a5': 10e3}
RATE, T_END, HOLD, SETTLE = 10.0, 60.0, 5.0, 1.0          # Hz, s, s, s
NOISE = 3e-4                                               # m
#: The tip force's random walk [N/sqrt(s)] between the steps (the steps themselves are
#: caught by the filter's gate and restart: measured 0.2 / 0.1 / 0.02 / 0.01 / 0.005 ->
#: RMS 0.098 (no restart) / 0.045 / 0.026 / 0.025 / 0.025 N).
Q_FORCE = float(sys.argv[1]) if len(sys.argv) > 1 else 0.01


def _schedule(rng):
    """A tip force [N] per hold: 0, then random directions and sizes up to 0.3 N."""
    out = [np.zeros(3)]
    for _ in range(int(T_END / HOLD)):
        d = rng.normal(size=3)
        out.append(rng.uniform(0.0, 0.3) * d / np.linalg.norm(d))
    return out


def _shape_error(a, b) -> float:
    """Largest plate-centre distance [m] between two states (the whole length)."""
    return float(np.linalg.norm(a.plate_positions - b.plate_positions, axis=1).max())


def run_tip_force(rng) -> dict:
    arm = sm.load_arm(ARM)
    known = sm.Loads(gravity=G)
    forces = _schedule(rng)
    flt = sm.LoadFilter(arm, unknown=('tip_force',), loads=known,
                        prior={'tip_force': 0.3}, process_noise={'tip_force': Q_FORCE})
    open_loop = sm.solve(arm, P, known)
    errs, shape_f, shape_o, inside, update_s, snapped = [], [], [], [], [], 0
    var, nees = [], []
    series = []              # t, true force, estimate, sigma, shape errors fused / open
    truth = None
    limit = chi2.ppf(0.95, 3)
    for k in range(int(T_END * RATE)):
        t = k / RATE
        f = forces[int(t // HOLD)]
        truth = sm.solve(arm, P, sm.Loads(gravity=G, tip_force=tuple(f)), start=truth)
        z = truth.tip_position + rng.normal(0.0, NOISE, 3)
        t0 = time.perf_counter()
        got = flt.update(t, P, [sm.TipPosition(z, NOISE ** 2)])
        update_s.append(time.perf_counter() - t0)
        snapped += bool(truth.snapped)
        series.append((t, *f, *got.values['tip_force'], *got.sigma['tip_force'],
                       _shape_error(got.state, truth), _shape_error(open_loop, truth)))
        if (t % HOLD) >= SETTLE:
            d = got.values['tip_force'] - f
            errs.append(d)
            nees.append(float(d @ np.linalg.solve(got.covariance, d)))
            inside.append(nees[-1] <= limit)
            var.append(float(np.trace(got.covariance)))
            shape_f.append(_shape_error(got.state, truth))
            shape_o.append(_shape_error(open_loop, truth))
    errs = np.array(errs)
    # Same-run baselines: a plain warm solve and one with sensitivities along the truth.
    warm, sens = [], []
    st = sm.solve(arm, P, known)
    for k in range(200):
        ld = sm.Loads(gravity=G, tip_force=(0.0, 0.0, -0.1 - 1e-4 * k))
        t0 = time.perf_counter()
        st = sm.solve(arm, P, ld, start=st)
        warm.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        sm.solve(arm, P, ld, start=st, sensitivities=True)
        sens.append(time.perf_counter() - t0)
    return {'rms_force_error_N': float(np.sqrt(np.mean(np.sum(errs ** 2, axis=1)))),
            # what the filter's own covariance says that error should be (the bound the
            # measurements set: 0.3 mm markers over 1-5 s after each step)
            'rms_force_sigma_N': float(np.sqrt(np.mean(var))),
            'nees_mean': float(np.mean(nees)), 'restarts': flt.restarts,
            'rms_force_error_per_axis_N': np.sqrt(np.mean(errs ** 2, axis=0)).tolist(),
            'shape_error_fused_mm_median': 1e3 * float(np.median(shape_f)),
            'shape_error_fused_mm_max': 1e3 * float(np.max(shape_f)),
            'shape_error_open_loop_mm_median': 1e3 * float(np.median(shape_o)),
            'coverage_95': float(np.mean(inside)),
            'update_ms_median': 1e3 * float(np.median(update_s)),
            'warm_solve_ms_median': 1e3 * float(np.median(warm)),
            'warm_solve_with_sensitivities_ms_median': 1e3 * float(np.median(sens)),
            'truth_snaps': snapped, '_series': np.array(series)}


def run_offsets(rng) -> dict:
    """Pressure offsets with no load: the channels sweep slowly (tip positions at one set
    of pressures see 3 of 6 offset directions; as the pressures move, the rest)."""
    arm = sm.load_arm(ARM)
    offsets = rng.uniform(-2e3, 2e3, len(arm.channels))
    base = np.full(len(arm.channels), 40e3)
    flt = sm.LoadFilter(arm, unknown=('pressure_offset',), loads=sm.Loads(gravity=G),
                        prior={'pressure_offset': 5e3}, process_noise={'pressure_offset': 1.0})
    truth = None
    for k in range(int(T_END * RATE)):
        t = k / RATE
        p = base + 30e3 * np.sin(2 * np.pi * t / np.array([7.0, 9.0, 11.0, 13.0, 17.0, 19.0]))
        truth = sm.solve(arm, p + offsets, sm.Loads(gravity=G), start=truth)
        z = truth.tip_position + rng.normal(0.0, NOISE, 3)
        got = flt.update(t, p, [sm.TipPosition(z, NOISE ** 2)])
    err = got.values['pressure_offset'] - offsets
    return {'offset_error_kPa_max': 1e-3 * float(np.abs(err).max()),
            'offset_sigma_kPa': (1e-3 * got.sigma['pressure_offset']).tolist(),
            'rank_last_update': got.observability.rank,
            'n_unknowns': got.observability.n_unknowns}


def run_imu(rng) -> dict:
    arm = sm.load_arm(ARM)
    known = sm.Loads(gravity=G)
    f = np.array([0.1, -0.05, -0.1])
    truth = sm.solve(arm, P, sm.Loads(gravity=G, tip_force=tuple(f)))
    rot = truth.rotations[truth.plate_index[3]]
    g_plate = rot.T @ np.array(G) / 9.81
    flt = sm.LoadFilter(arm, unknown=('tip_force',), loads=known, prior={'tip_force': 0.3},
                        process_noise={'tip_force': 1e-3})
    sd = 0.01                                                  # ~0.6 deg per sample
    for k in range(int(T_END * RATE)):
        d = g_plate + rng.normal(0.0, sd, 3)
        got = flt.update(k / RATE, P, [sm.PlateGravity(3, d, sd ** 2)])
    return {'force_error_N': (got.values['tip_force'] - f).tolist(),
            'force_sigma_N': got.sigma['tip_force'].tolist(),
            'rank': got.observability.rank,
            'unobservable': [dict(d) for d in got.observability.unobservable],
            'shape_error_mm': 1e3 * _shape_error(got.state, truth)}


def _figure(series: np.ndarray) -> None:
    """bench/figures/estimation.png: the estimated and true tip force over time (2 sigma
    bands) and the whole-length shape error fused against open loop."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t = series[:, 0]
    fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for j, (c, name) in enumerate(zip(('tab:blue', 'tab:orange', 'tab:green'), 'xyz')):
        est, sd = series[:, 4 + j], series[:, 7 + j]
        axes[0].plot(t, series[:, 1 + j], color=c, lw=1, ls='--')
        axes[0].plot(t, est, color=c, lw=1.2, label=f'F_{name}')
        axes[0].fill_between(t, est - 2 * sd, est + 2 * sd, color=c, alpha=0.15)
    axes[0].set(ylabel='tip force [N]', title='spatial_40mm: tip force from a 10 Hz tip '
                'marker (0.3 mm); dashed: truth, bands: 2 sigma')
    axes[0].legend(fontsize=8, ncol=3)
    axes[1].semilogy(t, 1e3 * series[:, 11], color='0.5', label='open loop')
    axes[1].semilogy(t, 1e3 * series[:, 10], color='k', label='fused')
    axes[1].set(xlabel='t [s]', ylabel='shape error [mm]\n(largest plate distance)')
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    out = Path(__file__).resolve().parent / 'figures' / 'estimation.png'
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main() -> int:
    rng = np.random.default_rng(2026)
    sm.estimate(sm.load_arm(ARM), P, [sm.TipPosition((0.0, 0.0, 0.2), 1e-6)],
                loads=sm.Loads(gravity=G))                  # kernels compiled
    tip = run_tip_force(rng)
    _figure(tip.pop('_series'))
    out = {"tip_force": tip, "pressure_offset": run_offsets(rng),
           'imu_plate_3': run_imu(rng)}
    OUT.mkdir(exist_ok=True)
    (OUT / 'estimation.json').write_text(json.dumps(out, indent=2))
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
