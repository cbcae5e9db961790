# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Run aligned log samples through the same estimator core as the live node."""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

import softarm_model as sm

from ..covariance import ModelError, model_error, tip_pose_covariance
from ..estimator_core import EstimatorCore, Settings
from . import metrics
from .logread import LogData

__all__ = ['ReplayResult', 'replay', 'summarize']

PRESSURE_BIN_PA = 10e3        # pressure levels of the summary table
STEADY_RATE_PA_S = 3e3        # |dP/dt| below this counts as steady state


@dataclass
class ReplayResult:
    """Per-sample arrays (NaN where the model found no equilibrium) and run statistics."""

    t_s: np.ndarray
    pressures: np.ndarray
    load_n: np.ndarray
    model: np.ndarray             # (n, n_plates, 3) predicted plate positions, base frame [m]
    measured: np.ndarray          # (n, n_plates, 3) measured, base frame [m]
    model_poses: np.ndarray       # (n, n_plates, 7) predicted poses, base frame
    mean_error: np.ndarray        # whole-length average distance error [m]
    tip_error: np.ndarray         # [m]
    direction_model: np.ndarray   # rad (spatial arms)
    direction_measured: np.ndarray
    fit_r2: np.ndarray            # orthogonal fit (Section 4.4)
    fit_rmse: np.ndarray
    steady: np.ndarray
    wall_s: float = 0.0
    failures: int = 0
    notes: list = field(default_factory=list)
    snapped: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))   # branch ended
    multiple: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # warm != cold
    input_ns: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # sample stamp
    fit_r2_regression: np.ndarray = field(default_factory=lambda: np.zeros(0))   # y on x
    tip_sigma: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # model, [m]
    mahalanobis2: np.ndarray = field(default_factory=lambda: np.zeros(0))    # tip error
    # The tip pose covariance from the pressure noise alone [m^2, rad^2], and the floor the
    # ellipsoid test added to it (the node adds its own, with a guess where none is known).
    tip_cov: np.ndarray = field(default_factory=lambda: np.zeros((0, 6, 6)))
    floor: ModelError | None = None
    states: list = field(default_factory=list)   # the ArmState per sample (None: unsolved)


NO_FLOOR = ModelError(0.0, 0.0, 'none')
CHI2_3_95 = 7.814727903251178     # 95 % quantile of chi-square with 3 degrees of freedom


def mahalanobis2(e: np.ndarray, cov: np.ndarray) -> float:
    """``e^T cov^+ e`` [-] over the support of ``cov`` [m^2]; inf where ``e`` [m] has a part
    outside it (a planar arm predicts no spread out of its plane: with no measurement
    noise, any measured offset there is outside every ellipsoid); nan for a non-finite
    ``cov``."""
    if not np.isfinite(cov).all():
        return math.nan
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    z = v.T @ e
    null = w <= 1e-12 * max(float(w.max()), 0.0)
    if (np.abs(z[null]) > 1e-12).any():
        return math.inf
    return float(np.sum(z[~null] ** 2 / w[~null]))


def replay(log: LogData, arm: sm.Arm, settings: Settings | None = None,
           progress=None, covariance: bool = True,
           mocap_sigma_m: float = 0.3e-3, floor: ModelError | None = None) -> ReplayResult:
    """Solve every aligned sample (warm-started) and compute the paper's metrics.

    The samples carry their pressures and loads from the node's input stage (see
    :func:`~softarm_ros.replay.logread.read_log`); ``settings`` default to the ones the log
    was read with, branch check on.  With ``settings.check_branch`` each sample is also
    solved cold, so samples where the model has more than one equilibrium are counted and
    summarized apart.  With ``covariance`` each sample also gets the model's first-order
    tip covariance, the node's (:func:`softarm_ros.covariance.tip_pose_covariance`: its
    pressure variances, ``pressure_variance`` or the sensors', and the model-error
    ``floor``, default the parameters' or the arm file's calibration, else none), and the
    measured tip is tested
    against the 95 % ellipsoid of that covariance plus the measurement's
    (``mocap_sigma_m`` per axis on the tip and on the base plate).
    """
    if settings is None:                 # as read, plus the branch check
        settings = dataclasses.replace(log.config.settings if log.config is not None
                                       else Settings(), check_branch=True)
    core = EstimatorCore(arm, sm.Loads(), settings)
    if floor is None:
        v = log.config.values if log.config is not None else {}
        floor = model_error(arm, v.get('model_position_sigma', -1.0),
                            v.get('model_rotation_sigma', -1.0), guess=False)
    n, n_pl = len(log.samples), arm.n_plates
    out = {k: np.full(n, np.nan) for k in ('mean', 'tip', 'dm', 'dmeas', 'r2', 'rmse', 'load',
                                           'r2reg')}
    model = np.full((n, n_pl, 3), np.nan)
    poses = np.full((n, n_pl, 7), np.nan)
    meas = np.full((n, n_pl, 3), np.nan)
    snapped, multiple = np.zeros(n, bool), np.zeros(n, bool)
    sigma, d2 = np.full((n, 3), np.nan), np.full(n, np.nan)
    tip_cov = np.full((n, 6, 6), np.nan)
    states: list = [None] * n
    meas_cov = 2.0 * mocap_sigma_m ** 2 * np.eye(3)
    input_ns = np.array([s.sample.stamp_ns for s in log.samples], np.int64)
    t0, failures = time.perf_counter(), 0
    for i, s in enumerate(log.samples):
        core.submit_sample(s.sample)
        res = core.solve_next(sensitivities='pressures' if covariance else False)
        meas[i] = metrics.to_base_frame(s.plates_world)
        load = s.loads
        out['load'][i] = float(np.linalg.norm(np.add(load.tip_force, load.tip_force_local))
                               + sum(c.tension for c in load.cables))
        if res is None or res.state is None:
            failures += 1
        else:
            st = res.state
            states[i] = st
            snapped[i], multiple[i] = st.snapped, st.branch == 'multiple'
            model[i], poses[i] = st.plate_positions, st.plate_poses
            out['mean'][i], out['tip'][i], _d = metrics.distance_errors(model[i], meas[i])
            if st.sensitivities is not None and s.sample.variances is not None:
                pose = tip_pose_covariance(st, s.sample.variances, NO_FLOOR)
                if pose is not None:
                    tip_cov[i] = pose
                cov = tip_cov[i, :3, :3] + floor.covariance[:3, :3]
                sigma[i] = np.sqrt(np.clip(np.diag(cov), 0.0, None))
                e = meas[i, -1] - model[i, -1]
                d2[i] = mahalanobis2(e, cov + meas_cov)
            if not arm.planar:
                out['dm'][i] = st.bend_direction[0]
        if not arm.planar:
            out['dmeas'][i], out['r2'][i], out['rmse'][i] = metrics.bend_plane_fit(
                meas[i, :, :2])
            out['r2reg'][i] = metrics.regression_r2(meas[i, :, :2])
        if progress is not None:
            progress(1)
    t = (np.array([s.stamp_ns for s in log.samples]) - log.start_ns) / 1e9 if n else np.zeros(0)
    p = np.array([s.pressures for s in log.samples]) if n else np.zeros((0, len(arm.channels)))
    rate = np.abs(np.gradient(p.max(axis=1), t)) if n > 2 else np.zeros(n)
    return ReplayResult(t, p, out['load'], model, meas, poses, out['mean'], out['tip'],
                        out['dm'], out['dmeas'], out['r2'], out['rmse'],
                        rate < STEADY_RATE_PA_S, wall_s=time.perf_counter() - t0,
                        failures=failures, snapped=snapped, multiple=multiple,
                        input_ns=input_ns, fit_r2_regression=out['r2reg'],
                        tip_sigma=sigma, mahalanobis2=d2, tip_cov=tip_cov, states=states,
                        floor=floor)


def summarize(r: ReplayResult, log: LogData, min_bend_m: float = 0.0) -> dict:
    """Run statistics and the all-samples errors, grouped by load and 10 kPa pressure bin.

    These average the per-sample error over every sample, ramps included; the paper's own
    Tables 1-3 are :func:`~softarm_ros.replay.tables.paper_table`.  Bend direction
    (Table 4) covers every sample, or, with ``min_bend_m`` > 0, those whose measured and
    predicted tips are at least that far from the base axis (the direction of a nearly
    straight arm is noise).
    """
    level = np.round(r.pressures.max(axis=1) / PRESSURE_BIN_PA) * PRESSURE_BIN_PA \
        if len(r.t_s) else np.zeros(0)
    groups = []
    for load in np.unique(np.round(r.load_n, 2)):
        for p in np.unique(level):
            sel = (np.round(r.load_n, 2) == load) & (level == p)
            ok = sel & np.isfinite(r.mean_error)
            steady = ok & r.steady
            groups.append(dict(load_n=float(load), pressure_kpa=float(p / 1e3),
                               samples=int(sel.sum()), steady_samples=int(steady.sum()),
                               mean_error_mm=_mm(r.mean_error[ok]),
                               tip_error_mm=_mm(r.tip_error[ok]),
                               steady_mean_error_mm=_mm(r.mean_error[steady]),
                               steady_tip_error_mm=_mm(r.tip_error[steady])))
    dur = (log.end_ns - log.start_ns) / 1e9
    out = dict(samples=len(r.t_s), failures=r.failures, unaligned=log.unaligned,
               incomplete_frames=log.incomplete_frames, clock_jumps=log.clock_jumps,
               backward_stamps=log.backward_stamps,
               bad_pressures=log.bad_pressures, bad_frames=log.bad_frames,
               bad_wrenches=log.bad_wrenches,
               truncated=log.truncated, log_duration_s=dur, wall_s=r.wall_s,
               samples_per_s=len(r.t_s) / r.wall_s if r.wall_s else float('nan'),
               realtime_factor=dur / r.wall_s if r.wall_s else float('nan'),
               mean_error_mm=_mm(r.mean_error), tip_error_mm=_mm(r.tip_error), groups=groups,
               branch_snaps=int(r.snapped.sum()), multiple_equilibria=int(r.multiple.sum()))
    ok = np.isfinite(r.mahalanobis2) if len(r.mahalanobis2) else np.zeros(0, bool)
    if ok.any():
        # How often the measured tip lies inside the 95 % ellipsoid of the predicted
        # (pressure noise) plus measurement covariance: 0.95 if noise were all there is.
        out.update(inside_95_fraction=float(np.mean(r.mahalanobis2[ok] <= CHI2_3_95)),
                   tip_sigma_mm_median=1e3 * float(np.median(np.linalg.norm(
                       r.tip_sigma[ok], axis=1))))
    if r.multiple.any():
        # Where the model has two equilibria the error depends on the branch: apart.
        one = ~r.multiple
        out.update(mean_error_mm_unique=_mm(r.mean_error[one]),
                   tip_error_mm_unique=_mm(r.tip_error[one]),
                   mean_error_mm_multiple=_mm(r.mean_error[r.multiple]),
                   tip_error_mm_multiple=_mm(r.tip_error[r.multiple]))
    d = metrics.angle_error_deg(r.direction_model, r.direction_measured)
    use = np.isfinite(d)
    if use.any() and min_bend_m > 0:
        use &= (np.hypot(r.measured[:, -1, 0], r.measured[:, -1, 1]) >= min_bend_m) & (
            np.hypot(r.model[:, -1, 0], r.model[:, -1, 1]) >= min_bend_m)
    if use.any():
        reg = r.fit_r2_regression[use] if len(r.fit_r2_regression) else np.full(1, np.nan)
        out.update(direction_samples=int(use.sum()), direction_min_bend_mm=1e3 * min_bend_m,
                   direction_rmse_deg=float(np.sqrt(np.mean(d[use] ** 2))),
                   direction_mean_error_deg=float(np.mean(d[use])),
                   bend_plane_r2_orthogonal_median=float(np.nanmedian(r.fit_r2[use])),
                   bend_plane_r2_orthogonal_min=float(np.nanmin(r.fit_r2[use])),
                   bend_plane_r2_regression_median=float(np.nanmedian(reg)),
                   bend_plane_r2_regression_min=float(np.nanmin(reg)),
                   bend_plane_rmse_max_mm=1e3 * float(np.nanmax(r.fit_rmse[use])))
    return out


def _mm(v) -> float:
    v = np.asarray(v)
    v = v[np.isfinite(v)]
    return 1e3 * float(v.mean()) if v.size else float('nan')
