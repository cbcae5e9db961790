# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The paper's Tables 1-3 as the paper defines them (Section 4.2-4.4).

The paper compares the model at each held pressure level (0, 40 and 80 kPa) with the
measured shape averaged over at least three trials, each recorded during inflation and
deflation; a force-width case's figure is then the mean over its levels.  Here: the
samples of each load whose highest channel pressure lies within ``band_pa`` of a level are
averaged per trial, the trial means averaged with equal weight, and the model is solved at
the pressure vector averaged the same way.  A trial begins where the pressure leaves rest.
Averaging inflation and deflation together is what halves the mid-pressure errors of the
per-sample statistics (:func:`~softarm_ros.replay.run.summarize`'s ``groups``).
"""
from __future__ import annotations

import numpy as np

import softarm_model as sm

from . import metrics
from .logread import LogData
from .run import ReplayResult

__all__ = ['LEVELS_KPA', 'BAND_PA', 'trials', 'paper_table']

LEVELS_KPA = (0.0, 40.0, 80.0)      # the paper's compared pressures
BAND_PA = 2.5e3                     # a sample belongs to a level within this [Pa]
MIN_SAMPLES = 5                     # a (load, level) row needs this many samples


def trials(pmax_pa: np.ndarray, rest_pa: float = 2 * BAND_PA) -> np.ndarray:
    """Trial index of every sample (:func:`softarm_model.calibration.trial_index`)."""
    from softarm_model.calibration import trial_index
    return trial_index(pmax_pa, rest_pa)


def paper_table(r: ReplayResult, log: LogData, arm: sm.Arm, *,
                levels_kpa=LEVELS_KPA, band_pa: float = BAND_PA,
                steps: int = sm.DEFAULT_STEPS, tol: float = sm.DEFAULT_TOL) -> dict:
    """Rows (load, level) with the model-vs-averaged-shape errors, and the per-load means.

    Returns ``{'rows': [...], 'loads': [...]}``; lengths in mm, pressures in kPa.  A level
    with fewer than :data:`MIN_SAMPLES` samples in its band is left out (and named in
    ``missing_levels_kpa`` when no load has it).
    """
    n = len(r.t_s)
    if not n:
        return dict(rows=[], loads=[], missing_levels_kpa=list(levels_kpa))
    pmax = r.pressures.max(axis=1)
    trial = trials(pmax)
    ok = np.all(np.isfinite(r.measured), axis=(1, 2))
    loads_round = np.round(r.load_n, 2)
    rows, missing = [], set(levels_kpa)
    for load in np.unique(loads_round):
        for level in levels_kpa:
            sel = ok & (loads_round == load) & (np.abs(pmax - 1e3 * level) <= band_pa)
            if sel.sum() < MIN_SAMPLES:        # e.g. the one sample before a first wrench
                continue
            missing.discard(level)
            ids = np.unique(trial[sel])
            # Trial means, then their mean: shapes and pressures weighted alike.
            shape = np.mean([r.measured[sel & (trial == k)].mean(axis=0) for k in ids], axis=0)
            p = np.mean([r.pressures[sel & (trial == k)].mean(axis=0) for k in ids], axis=0)
            first = int(np.flatnonzero(sel)[0])
            state = sm.solve(arm, p, log.samples[first].loads, steps=steps, tol=tol)
            row = dict(load_n=float(load), pressure_kpa=float(level), trials=int(ids.size),
                       samples=int(sel.sum()), model_pressures_kpa=(p / 1e3).round(2).tolist(),
                       converged=bool(state.converged))
            if state.converged:
                mean, tip, _ = metrics.distance_errors(state.plate_positions, shape)
                row.update(mean_error_mm=1e3 * mean, tip_error_mm=1e3 * tip)
            else:
                row.update(mean_error_mm=float('nan'), tip_error_mm=float('nan'))
            rows.append(row)
    per_load = []
    for load in sorted({row['load_n'] for row in rows}):
        mine = [row for row in rows if row['load_n'] == load]
        per_load.append(dict(load_n=load, levels_kpa=[row['pressure_kpa'] for row in mine],
                             mean_error_mm=float(np.mean([x['mean_error_mm'] for x in mine])),
                             tip_error_mm=float(np.mean([x['tip_error_mm'] for x in mine]))))
    return dict(rows=rows, loads=per_load, band_kpa=band_pa / 1e3,
                missing_levels_kpa=sorted(missing))
