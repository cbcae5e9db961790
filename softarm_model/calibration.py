# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Pressure-channel calibration fitted to a log: :func:`fit`.

The map it fits, ``p_model = max(0, gain * lag(p_measured) + offset_pa)`` per channel, is
:class:`~softarm_model.channels.Calibration` (the block an arm file carries; re-exported
here with :class:`ChannelCalibration`, :class:`LagFilter` and :func:`lag_filter`).
:func:`fit` fits it to measured plate positions by bounded least squares
(``scipy.optimize.least_squares``) with the residual Jacobian from the model's own
sensitivities, warm-started along the log.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ._types import ArrayLike
from .channels import BOUNDS, Calibration, ChannelCalibration, LagFilter, lag_filter
from .design import Arm
from .errors import InputError
from .statics import solve
from .status import Status

__all__ = ['ChannelCalibration', 'Calibration', 'LagFilter', 'lag_filter', 'CalibrationFit',
           'fit', 'FIT_CHOICES', 'split_by_trial', 'trial_index']

FIT_CHOICES = ('offsets', 'gains', 'lag', 'law')
LAW_BOUNDS = (0.5, 2.0)     # the actuator law's force_scale
MIN_EXCITATION_PA = 5e3     # a channel never above this in the fit data is not identified


def trial_index(pmax_pa: ArrayLike, rest_pa: float = 5e3) -> np.ndarray:
    """Trial number of every sample: it increments where the highest channel pressure
    leaves rest (above ``rest_pa``, after having fallen below half of it: sensor noise at
    the threshold does not start a new trial)."""
    pmax = np.asarray(pmax_pa, float)
    trial, k, up = np.zeros(len(pmax), np.int64), 0, False
    for i, v in enumerate(pmax):
        if not up and v > rest_pa:
            up, k = True, k + 1
        elif up and v < 0.5 * rest_pa:
            up = False
        trial[i] = k
    return trial


def split_by_trial(pmax_pa: np.ndarray, rest_pa: float = 5e3,
                   fraction: float = 0.6) -> tuple[np.ndarray, str]:
    """(mask of the fitting samples, how): whole trials (:func:`trial_index`) when there
    are two or more, the rest held out; else the first ``fraction`` of the samples."""
    trial = trial_index(pmax_pa, rest_pa)
    n_trials = int(trial.max()) if trial.size else 0
    if n_trials >= 2:
        keep = max(1, int(math.floor(fraction * n_trials + 0.5)))
        keep = min(keep, n_trials - 1)
        return trial <= keep, f'by trial: {keep} of {n_trials} fitted'
    n = len(pmax_pa)
    return np.arange(n) < int(fraction * n), f'by time: first {100 * fraction:.0f} % fitted'



@dataclass(frozen=True, eq=False)
class CalibrationFit:
    """What :func:`fit` found.

    ``calibration``; per channel ``std`` (standard errors, same keys) and ``identified``
    (False: the data cannot fix it, left at the prior); ``before`` / ``after``: held-out
    whole-length and tip errors [m] with the prior and the fitted calibration, both on the
    held-out samples that both solved (``samples``; ``held_out`` of them in all,
    ``unsolved`` where that calibration's solve failed); ``fit_mask``
    and ``held_out`` sample masks; optimizer ``cost``, ``nfev``, ``message``, and
    ``status`` (a :class:`~softarm_model.Status`: ``CONVERGED`` where the optimizer met its
    tolerance, ``ITERATION_LIMIT`` where it spent its evaluations, ``NOTHING_TO_FIT``).
    """

    calibration: Calibration
    std: dict
    identified: dict
    before: dict
    after: dict
    fit_mask: np.ndarray
    held_out: np.ndarray
    cost: float
    nfev: int
    message: str
    status: Status = Status.CONVERGED
    parameters: tuple = field(default=())
    split: str = ''
    force_scale: float | None = None      # the law's fitted force scale ('law')
    force_scale_std: float | None = None
    warnings: tuple = ()
    held_out_tip_error_m: tuple = ()         # (before, after) per held-out sample [m]


def _held(p: np.ndarray) -> np.ndarray:
    """Each channel's last reading held over gaps (NaN before its first: its first)."""
    p = p.copy()
    for k in range(p.shape[1]):
        col = p[:, k]
        ok = np.isfinite(col)
        if not ok.any():
            col[:] = 0.0
            continue
        last = np.maximum.accumulate(np.where(ok, np.arange(len(col)), -1))
        first = np.flatnonzero(ok)[0]
        col[:] = col[np.where(last < 0, first, last)]
    return p


def _errors(model: np.ndarray, measured: np.ndarray) -> dict:
    d = np.linalg.norm(model - measured, axis=2)         # (n, n_plates)
    ok = np.all(np.isfinite(d), axis=1)
    if not ok.any():
        return dict(mean_error_m=float('nan'), tip_error_m=float('nan'), samples=0)
    return dict(mean_error_m=float(d[ok, 1:].mean()), tip_error_m=float(d[ok, -1].mean()),
                samples=int(ok.sum()))


class _Problem:
    """Residual and Jacobian of the fit; one warm solve sweep per parameter vector."""

    def __init__(self, arm, series_t, series_p, idx, loads, measured, params, prior,
                 steps, tol):
        self.arm, self.t, self.p, self.idx = arm, series_t, series_p, idx
        self.loads, self.measured, self.params, self.prior = loads, measured, params, prior
        self.steps, self.tol, self.cache, self.nfev = steps, tol, None, 0
        self.names = list(arm.channels)

    def calibration(self, x) -> Calibration:
        fields = {n: dict(vars(self.prior.channel(n))) for n in self.names}
        for (ch, key), v in zip(self.params, x):
            if ch != 'law':
                fields[ch][key] = float(v)
        return Calibration(tuple((n, ChannelCalibration(**fields[n])) for n in self.names))

    def arm_at(self, x):
        """The arm with the law's force scale of ``x`` (cached: compiled arrays kept)."""
        import dataclasses
        scale = [float(v) for (ch, _k), v in zip(self.params, x) if ch == 'law']
        if not scale:
            return self.arm
        arms = self.__dict__.setdefault('_arms', {})
        if scale[0] not in arms:
            if len(arms) > 16:
                arms.clear()
            arms[scale[0]] = dataclasses.replace(self.arm, law=dataclasses.replace(
                self.arm.law, force_scale=scale[0]))
        return arms[scale[0]]

    def _model_p(self, cal: Calibration) -> np.ndarray:
        return cal.apply(self.t, self.p, self.names)[self.idx]

    def _solve(self, x, sensitivities=True):
        if sensitivities and self.cache is not None and np.array_equal(self.cache[0], x):
            return self.cache[1]
        self.nfev += 1
        pm = self._model_p(self.calibration(x))
        plates = np.full(self.measured.shape, np.nan)
        jac = np.zeros(self.measured.shape + (len(self.names),))
        prev, arm = None, self.arm_at(x)
        for i, (p, ld) in enumerate(zip(pm, self.loads)):
            st = solve(arm, p, ld, start=prev, steps=self.steps, tol=self.tol,
                       sensitivities='pressures' if sensitivities else False)
            if st.converged and not sensitivities:
                prev = st
                plates[i] = st.plate_positions
                continue
            if st.converged and st.sensitivities is not None:
                prev = st
                plates[i] = st.plate_positions
                jac[i] = np.nan_to_num(st.plate_jacobian)
        if not sensitivities:
            return pm, plates, jac
        self.cache = (x.copy(), (pm, plates, jac))
        return self.cache[1]

    def residual(self, x):
        _pm, plates, _j = self._solve(x)
        r = (plates - self.measured)[:, 1:]
        return np.nan_to_num(r, nan=0.05).ravel()      # an unsolved sample: 5 cm misfit

    def jacobian(self, x):
        pm, plates, jac = self._solve(x)
        cols = []
        for j, (ch, key) in enumerate(self.params):
            if ch == 'law':         # no variational column for the law: finite differences
                h = 1e-3
                xp = x.copy()
                xp[j] += h
                _p, up, _j = self._solve(xp, sensitivities=False)
                cols.append(np.nan_to_num(((up - plates) / h)[:, 1:]).ravel())
                continue
            k = self.names.index(ch)
            dp = self._dp(x, j, k, key, pm)
            cols.append((jac[:, 1:, :, k] * dp[:, None, None]).ravel())
        return np.column_stack(cols)

    def _dp(self, x, j, k, key, pm):
        """d(model pressure of channel k at the fit samples)/d(parameter j)."""
        on = pm[:, k] > 0.0                               # clamped at 0: no derivative
        cal = self.calibration(x).channel(self.names[k])
        if key == 'offset_pa':
            return on * 1.0
        lagged = lag_filter(self.t, self.p[:, k], cal.lag_rise_s, cal.lag_fall_s)[self.idx]
        if key == 'gain':
            return on * lagged
        h = 1e-4 + 1e-3 * x[j]
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] = max(x[j] - h, 0.0)
        cp, cm = (self.calibration(v).channel(self.names[k]) for v in (xp, xm))
        fp = lag_filter(self.t, self.p[:, k], cp.lag_rise_s, cp.lag_fall_s)[self.idx]
        fm = lag_filter(self.t, self.p[:, k], cm.lag_rise_s, cm.lag_fall_s)[self.idx]
        return on * cal.gain * (fp - fm) / (xp[j] - xm[j])


def fit(arm: Arm, series_t_s: np.ndarray, series_p_pa: np.ndarray, sample_index: np.ndarray,
        loads: Sequence, measured_plates: np.ndarray, *, what: Sequence[str] = ('offsets',
                                                                               'gains'),
        fit_mask: np.ndarray | None = None, prior: Calibration | None = None,
        steps: int = 18, tol: float = 1e-8, max_samples: int = 240) -> CalibrationFit:
    """Fit the channel calibration of ``arm`` to measured plate positions.

    ``series_t_s`` (m,) and ``series_p_pa`` (m, n_channels): the measured pressure series
    at its own rate (the lag acts on it); ``sample_index`` (n,): for each measurement, the
    series row in force; ``loads`` (n,) the loads of each sample; ``measured_plates`` (n,
    n_plates, 3) [m] in the base frame.  ``what``: any of :data:`FIT_CHOICES`.
    ``fit_mask``: samples to fit on (default :func:`split_by_trial`), the rest held out.
    At most ``max_samples`` evenly spaced fit samples are solved per evaluation.
    """
    bad = [w for w in what if w not in FIT_CHOICES]
    if bad or not what:
        raise InputError(f'fit must name some of {list(FIT_CHOICES)}; got {list(what)}')
    names = list(arm.channels)
    t = np.asarray(series_t_s, float)
    p = _held(np.asarray(series_p_pa, float))
    idx = np.asarray(sample_index, int)
    meas = np.asarray(measured_plates, float)
    if p.shape != (len(t), len(names)) or len(idx) != len(meas) or len(loads) != len(meas):
        raise InputError('fit: series, samples, loads and measurements disagree in size')
    prior = prior or Calibration()
    split = 'given'
    if fit_mask is None:
        fit_mask, split = split_by_trial(p[idx].max(axis=1))
    fit_mask = np.asarray(fit_mask, bool)
    held = ~fit_mask
    rows = np.flatnonzero(fit_mask)
    if len(rows) > max_samples:
        rows = rows[np.linspace(0, len(rows) - 1, max_samples).round().astype(int)]
    excited = {n: bool(p[idx[fit_mask], k].max(initial=0.0) >= MIN_EXCITATION_PA)
               for k, n in enumerate(names)}
    keys = {'offsets': ('offset_pa',), 'gains': ('gain',), 'lag': ('lag_rise_s',
                                                                   'lag_fall_s')}
    params = tuple((n, key) for n in names if excited[n] for w in what if w != 'law'
                   for key in keys[w])
    if 'law' in what and any(excited.values()):
        params += (('law', 'force_scale'),)
    x0 = np.array([getattr(prior.channel(n), key) if n != 'law'
                   else float(getattr(arm.law, 'force_scale', 1.0)) for n, key in params],
                  float)
    if 'lag' in what:                          # from zero the lag's derivative vanishes
        x0 = np.array([max(v, 0.1) if key.startswith('lag') else v
                       for v, (_n, key) in zip(x0, params)])
    lo = np.array([BOUNDS.get(key, LAW_BOUNDS)[0] for _n, key in params])
    hi = np.array([BOUNDS.get(key, LAW_BOUNDS)[1] for _n, key in params])
    sub = [loads[int(i)] for i in rows]
    prob = _Problem(arm, t, p, idx[rows], sub, meas[rows], params, prior, steps, tol)
    if params:
        x_scale = np.array([{'offset_pa': 1e3, 'gain': 0.05, 'force_scale': 0.05}.get(key, 0.1)
                            for _n, key in params])
        res = least_squares(prob.residual, x0, jac=prob.jacobian, bounds=(lo, hi),
                            x_scale=x_scale, max_nfev=40, xtol=1e-8, ftol=1e-10)
        x, cost, message = res.x, float(res.cost), res.message
        status = Status.CONVERGED if res.status > 0 else Status.ITERATION_LIMIT
        jac = prob.jacobian(x)
        dof = max(1, jac.shape[0] - jac.shape[1])
        s2 = 2.0 * cost / dof
        try:
            cov = s2 * np.linalg.inv(jac.T @ jac)
            std_x = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        except np.linalg.LinAlgError:
            std_x = np.full(len(x), np.inf)
    else:
        x, cost, message, std_x = x0, 0.0, 'nothing to fit: no channel was pressurized', \
            np.zeros(0)
        status = Status.NOTHING_TO_FIT
    cal = prob.calibration(x)
    std: dict = {n: {} for n in names}
    identified = {n: excited[n] for n in names}
    scale: float | None = None
    scale_std: float | None = None
    warnings: list[str] = []
    for (n, key), v, s, a, b in zip(params, x, std_x, lo, hi):
        span = b - a
        at_bound = min(v - a, b - v) <= 1e-6 * span and not key.startswith('lag')
        if at_bound:
            # A fit that ends on its bound has not found the parameter: the model cannot
            # match the log that way (loads missing from --params / --scene, say).
            warnings.append(f'{n}.{key} = {v:g} ended at its bound [{a:g}, {b:g}]: not '
                            'identified (are the loads in the parameter or scene file the '
                            "log's?)")
        if n == 'law':
            if np.isfinite(s) and s <= 0.25 * span and not at_bound:
                scale, scale_std = float(v), float(s)
            continue
        std[n][key] = float(s)
        if not np.isfinite(s) or s > 0.25 * span or at_bound:
            identified[n] = False                       # the data cannot fix it
    cal = Calibration(tuple((n, cal.channel(n) if identified[n] else prior.channel(n))
                            for n in names))
    fitted_arm = arm if scale is None else prob.arm_at(np.array(
        [scale if n == 'law' else v for (n, _k), v in zip(params, x)]))
    before, after, (tip_before, tip_after) = _before_after(
        _evaluate(arm, prior, t, p, idx, loads, meas, held, steps, tol),
        _evaluate(fitted_arm, cal, t, p, idx, loads, meas, held, steps, tol), meas[held])
    if after['tip_error_m'] > before['tip_error_m']:
        warnings.append(f"held-out tip error rose {1e3 * before['tip_error_m']:.2f} -> "
                        f"{1e3 * after['tip_error_m']:.2f} mm: the calibration does not "
                        "generalize (overfit, or the trials differ)")
    return CalibrationFit(calibration=cal, std=std, identified=identified, before=before,
                          after=after, fit_mask=fit_mask, held_out=held, cost=cost,
                          nfev=prob.nfev, message=message, status=status, parameters=params,
                          split=split,
                          force_scale=scale, force_scale_std=scale_std,
                          warnings=tuple(warnings),
                          held_out_tip_error_m=(tip_before, tip_after))


def _evaluate(arm, cal, t, p, idx, loads, meas, mask, steps, tol) -> np.ndarray:
    """The model's plate positions [m] on the masked samples with calibration ``cal``
    (NaN where a solve found no equilibrium)."""
    rows = np.flatnonzero(mask)
    model = np.full((len(rows),) + meas.shape[1:], np.nan)
    if not len(rows):
        return model
    pm = cal.apply(t, p, list(arm.channels))[idx[rows]]
    prev = None
    for i, (q, r) in enumerate(zip(pm, rows)):
        st = solve(arm, q, loads[r], start=prev, steps=steps, tol=tol)
        if st.converged:
            prev = st
            model[i] = st.plate_positions
    return model


def _before_after(m_before, m_after, measured) -> tuple:
    """Held-out errors with the prior and the fit on the same samples: those both solved.
    Each dict carries ``samples`` (the common ones), ``held_out`` (all of them) and
    ``unsolved`` (where that calibration's solve failed); also the per-sample tip errors
    [m] (NaN where unsolved)."""
    ok_b = np.all(np.isfinite(m_before), axis=(1, 2))
    ok_a = np.all(np.isfinite(m_after), axis=(1, 2))
    both = ok_b & ok_a
    out = []
    for model, ok in ((m_before, ok_b), (m_after, ok_a)):
        e = _errors(model[both], measured[both])
        e.update(held_out=int(len(measured)), unsolved=int((~ok).sum()))
        out.append(e)
    tips = tuple(np.linalg.norm(m[:, -1] - measured[:, -1], axis=1) if len(m) else np.zeros(0)
                 for m in (m_before, m_after))
    return out[0], out[1], tips
