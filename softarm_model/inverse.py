# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Inverse statics: the pressures that put the tip at a target under given loads.

Bounded Levenberg-Marquardt on the tip error with the exact Jacobian ``d tip / d p``
(:class:`~softarm_model.sensitivity.TipModel`: each evaluation is one warm free-plane
shooting run carrying its variational equations).  It stops at the tip tolerance, not at
a step tolerance: ``scipy.optimize.least_squares`` (trf, same Jacobian) needed 20-60
forward solves and 37-110 ms per target here.  A cold start begins at the nearest of
:data:`LIBRARY_SIZE` forward solves at Sobol pressures (built once per arm, loads and
bounds, and kept with the result for tracking), on that solve's branch; further starts
are the next nearest entries, then seeded random pressures, and the best is kept.  An
unreachable target gives the closest tip found, ``reachable=False``; never an exception
for a target.
"""
from __future__ import annotations

import math
import numbers
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ._types import ArrayLike
from .design import Arm
from .errors import InputError
from .loads import Loads
from .result import ArmState
from .sensitivity import TipModel
from .statics import DEFAULT_STEPS, DEFAULT_TOL, pressure_vector, solve
from .status import Status

__all__ = ['InverseResult', 'inverse']

TIP_TOL = 1e-4          # m: a target is reached within this (the 0.1 mm)
_MISS_M = 1.0           # residual [m] of a trial without an equilibrium: far from anything


@dataclass(frozen=True, eq=False)
class InverseResult:
    """The pressures found for a target tip.

    ``pressures`` [Pa] in channel order; ``state`` the forward solution there (solved on
    first access, on the branch that was fitted); ``tip_error`` [m] the fitted tip's
    distance to the target; ``converged``: the run that produced it ended at the target
    tolerance; ``reachable``: ``tip_error <= tol``.  ``starts`` tried, ``evaluations``
    (forward solves), ``time_s`` wall time, ``status`` (a :class:`~softarm_model.Status`:
    ``CONVERGED``, ``AT_BOUNDS``, ``STALLED``, ``ITERATION_LIMIT``, ``NO_EQUILIBRIUM``) and
    ``message`` the optimizer's.  ``stable``: the
    state is a stable equilibrium (``state.stable``); ``branch``: ``'unique'`` when a cold
    solve of :attr:`pressures` (pressurize, then load: how the arm gets there from rest)
    reaches that state too, ``'multiple'`` when it reaches another one (``cold_tip``;
    None if none): then the arm holds the target only when it arrives along the path the
    inverse tracked.
    """

    pressures: np.ndarray
    tip_error: float
    converged: bool
    reachable: bool
    starts: int
    evaluations: int
    time_s: float
    message: str
    status: Status = Status.CONVERGED
    model: TipModel | _SolveModel | None = field(default=None, repr=False,
                                                 compare=False)   # warm for tracking
    snapshot: object = field(default=None, repr=False, compare=False)

    @cached_property
    def state(self) -> ArmState | None:
        """The forward solution at :attr:`pressures` (None if there was none)."""
        if self.model is None or not np.isfinite(self.tip_error):
            return None
        return self.model.state(self.pressures, self.snapshot)

    @property
    def stable(self) -> bool | None:
        """The state's stability (None: no state, or not assessed)."""
        return None if self.state is None else self.state.stable

    @cached_property
    def _cold(self) -> ArmState | None:
        if self.state is None or not self.state.converged:
            return None
        m = self.model
        assert m is not None                   # a state exists: so does its model
        return solve(m.arm, self.pressures, m.loads, steps=m.steps, tol=m.tol)

    @property
    def cold_tip(self) -> np.ndarray | None:
        """The tip [m] a cold solve of :attr:`pressures` reaches (None if none)."""
        return None if self._cold is None or not self._cold.converged else \
            self._cold.tip_position

    @property
    def branch(self) -> str | None:
        """``'unique'`` or ``'multiple'`` (see the class); None without a converged state."""
        if self.state is None or not self.state.converged:
            return None
        if self.cold_tip is None:
            return 'multiple'
        from .statics import branch_distance
        m = self.model
        assert m is not None
        gap = float(np.linalg.norm(self.cold_tip - self.state.tip_position))
        return 'multiple' if gap > branch_distance(m.arm, self.state, m.loads, steps=m.steps,
                                                   tol=m.tol) else 'unique'


class _SolveModel:
    """(converged, tip, d tip / d p) through :func:`solve`, warm from the last call: for
    spatial arms on the fixed bend plane, whose columns that twist the tip are NaN (the
    solve checks the twist; :class:`~softarm_model.sensitivity.TipModel` does not)."""

    def __init__(self, arm, loads, *, steps, tol, start=None):
        self.arm, self.loads, self.steps, self.tol = arm, loads, steps, tol
        self.prev, self.evaluations = start, 0

    library_size = 32                   # each sample is a full solve: fewer

    def snapshot(self):
        return self.prev

    def restore(self, snap):
        self.prev = snap

    def state(self, p, snap):
        return solve(self.arm, p, self.loads, start=snap, steps=self.steps, tol=self.tol)

    def __call__(self, p):
        self.evaluations += 1
        st = solve(self.arm, p, self.loads, start=self.prev, steps=self.steps, tol=self.tol,
                   sensitivities='pressures')
        if not st.converged or st.sensitivities is None:
            return False, None, None
        if np.isnan(st.tip_jacobian).any():          # columns the fixed plane cannot give
            return True, st.tip_position, np.nan_to_num(st.tip_jacobian)
        self.prev = st
        return True, st.tip_position, st.tip_jacobian


LIBRARY_SIZE = 256      # forward solves at quasi-random pressures that seed cold starts


_LIBRARIES: dict = {}   # a few recent libraries, keyed by arm, loads, settings and bounds


def _library(model, idx, base, lo, hi):
    """(pressures, tips, snapshots) of forward solves at Sobol pressures within the bounds,
    built once per arm, loads, solver settings and bounds (the fixed channels' pressures
    included): cold starts begin at the entry whose tip is nearest the target, on that
    entry's branch."""
    fixed = np.delete(base, idx)
    key = (id(model.arm), type(model).__name__, model.steps, model.tol, tuple(idx),
           fixed.tobytes(), lo.tobytes(), hi.tobytes())
    hit = _LIBRARIES.get(key)
    if hit is not None and hit[0] is model.arm and hit[1] == model.loads:
        return hit[2]
    from scipy.stats import qmc
    size = getattr(model, 'library_size', LIBRARY_SIZE)
    xs = lo + (hi - lo) * qmc.Sobol(len(idx), scramble=True, seed=7).random(size)
    ps, tips, snaps = [], [], []
    for x in xs[np.argsort(xs.sum(axis=1))]:        # low to high: short warm steps
        p = base.copy()
        p[idx] = x
        ok, tip, _jac = model(p)
        if ok:
            ps.append(x)
            tips.append(tip)
            snaps.append(model.snapshot())
    out = (np.array(ps).reshape(-1, len(idx)), np.array(tips).reshape(-1, 3), snaps)
    if len(_LIBRARIES) >= 8:
        _LIBRARIES.pop(next(iter(_LIBRARIES)))
    _LIBRARIES[key] = (model.arm, model.loads, out)
    return out


def _model(arm, loads, steps, tol, start) -> TipModel | _SolveModel:
    spatial_fixed = not arm.planar and arm.bend_plane == 'fixed'
    if spatial_fixed:
        return _SolveModel(arm, loads, steps=steps, tol=tol, start=start)
    return TipModel(arm, loads, steps=steps, tol=tol)


def _levenberg_marquardt(model, target, idx, base, x0, lo, hi, tol, max_iter=40):
    """Bounded Levenberg-Marquardt on the tip error, in variables scaled to the bounds,
    with a trust radius on the step (a full Gauss-Newton step of a strongly nonlinear arm
    jumps to a corner of the bounds, and into the law's dead zone where a channel has no
    effect).  Variables at a bound whose gradient points outward are held; steps are
    clipped to the bounds.  Returns (best error [m], pressures, iterations, message,
    snapshot, tip [m], d tip / d p there)."""
    p = base.copy()
    p[idx] = x = np.clip(x0, lo, hi)
    ok, tip, jac = model(p)
    if not ok:
        return np.inf, p, 0, 'no equilibrium at the start', None, None, None
    snap = model.snapshot()
    r = tip - target
    cost = float(r @ r)
    mu, radius, scale = 1e-6, 0.25, hi - lo
    for it in range(max_iter):
        if np.sqrt(cost) <= 0.1 * tol:
            return np.sqrt(cost), p, it, 'converged', snap, r + target, jac
        j = jac[:, idx] * scale                      # in scaled variables
        g = j.T @ r
        xs = (x - lo) / scale
        free = ~(((xs <= 0.0) & (g > 0)) | ((xs >= 1.0) & (g < 0)))
        free &= np.abs(j).sum(axis=0) > 0.0          # a channel in the dead zone is held
        if not free.any():
            return np.sqrt(cost), p, it, 'stopped at the pressure bounds', snap, r + target, jac
        jf = j[:, free]
        a = jf.T @ jf
        improved = False
        for _ in range(16):
            step = np.zeros(len(idx))
            try:
                step[free] = -np.linalg.solve(a + mu * (np.diag(np.diag(a)) + 1e-12 *
                                                        np.eye(len(a))), g[free])
            except np.linalg.LinAlgError:
                mu *= 10.0
                continue
            n = float(np.linalg.norm(step))
            if n > radius:
                step *= radius / n
            x_new = np.clip(x + step * scale, lo, hi)
            p_new = base.copy()
            p_new[idx] = x_new
            ok, tip_new, jac_new = model(p_new)
            if ok:
                r_new = tip_new - target
                c_new = float(r_new @ r_new)
                if c_new < cost:
                    # Gain ratio against the linear model decides the next radius.
                    pred = cost - float(np.sum((r + j @ step) ** 2))
                    rho = (cost - c_new) / pred if pred > 0 else 0.0
                    x, p, r, jac, cost, improved = x_new, p_new, r_new, jac_new, c_new, True
                    snap = model.snapshot()
                    if rho > 0.75:
                        radius, mu = min(1.0, 2.0 * radius), max(mu / 5.0, 1e-12)
                    elif rho < 0.25:
                        radius *= 0.5
                    break
            radius *= 0.25
            mu *= 4.0
            if radius < 1e-12:
                break
        if not improved:
            return (np.sqrt(cost), p, it,
                    'no further descent (closest point or a local minimum)', snap, r + target,
                    jac)
    return np.sqrt(cost), p, max_iter, 'iteration limit', snap, r + target, jac


#: The status of each way :func:`_levenberg_marquardt` ends.
_MESSAGE_STATUS = {
    'converged': Status.CONVERGED,
    'no equilibrium at the start': Status.NO_EQUILIBRIUM,
    'stopped at the pressure bounds': Status.AT_BOUNDS,
    'no further descent (closest point or a local minimum)': Status.STALLED,
    'iteration limit': Status.ITERATION_LIMIT,
}


#: Steps of :func:`_least_pressure`, and the Gauss-Newton steps that bring each back onto
#: the target (each one evaluation).
LEAST_ITER = 40
PROJECT_ITER = 4
#: The projected step (scaled to the bounds) below which the point is the nearest: 1e-3
#: of the pressure range (100 Pa for 100 kPa bounds), within the sensors' 275 Pa.
LEAST_STATIONARY = 1e-3


def _least_pressure(model, target, idx, base, p, tip, jac, lo, hi, tol, ref, snap):
    """Among the pressures that reach the target, the one nearest ``ref`` (the lower
    bounds: the least pressure; tracking: the previous answer), in variables scaled to the
    bounds: steps along the distance's gradient projected on the null space of the tip
    Jacobian (a full step lands on the nearest point of the linearized target set), each
    brought back onto the target by Gauss-Newton (:data:`PROJECT_ITER`), kept where the
    tip is within ``tol`` and the distance fell (the step halves otherwise).  ``tip``,
    ``jac``: at ``p``.  Returns (error [m], pressures, snapshot)."""
    scale = hi - lo

    def dist(x):
        return float(np.sum(((x - ref) / scale) ** 2))

    def at(x):
        q = base.copy()
        q[idx] = x
        return q
    model.restore(snap)
    x = p[idx].copy()
    err = float(np.linalg.norm(tip - target))
    alpha = 1.0
    held = np.zeros(len(x), bool)                    # channels held at a bound
    for _ in range(LEAST_ITER):
        xs = (x - ref) / scale
        # The active set: a channel at a bound that the descent pushes outward is held.
        for _k in range(len(x)):
            free = ~held
            j = jac[:, idx][:, free] * scale[free]
            jp = np.linalg.pinv(j, rcond=1e-9)
            step = np.zeros(len(x))
            step[free] = -(xs[free] - jp @ (j @ xs[free]))   # distance descent, tip fixed
            out = ~held & (((x <= lo) & (step < 0)) | ((x >= hi) & (step > 0)))
            if not out.any():
                break
            held |= out
        if float(np.linalg.norm(step)) < LEAST_STATIONARY:
            break                                     # stationary: the nearest point
        moved = False
        while alpha >= 1e-3 and not moved:
            x_try = np.clip(x + alpha * step * scale, lo, hi)
            ok_t, tip_t, jac_t = model(at(x_try))
            for _k in range(PROJECT_ITER):
                if not ok_t or float(np.linalg.norm(tip_t - target)) <= tol:
                    break
                jt = jac_t[:, idx][:, free] * scale[free]
                x_try[free] = np.clip(x_try[free] - (np.linalg.pinv(jt, rcond=1e-9)
                                                     @ (tip_t - target)) * scale[free],
                                      lo[free], hi[free])
                ok_t, tip_t, jac_t = model(at(x_try))
            # Armijo on the distance: at least a quarter of the decrease the step's
            # first-order model predicts (a full step on a curved target set overshoots,
            # and the projections then zig-zag across the nearest point).
            want = 0.25 * alpha * 2.0 * float(-(xs @ step))
            if (ok_t and float(np.linalg.norm(tip_t - target)) <= tol
                    and dist(x) - dist(x_try) >= want):
                x, tip, jac = x_try, tip_t, jac_t
                err, snap, moved = float(np.linalg.norm(tip - target)), model.snapshot(), True
                alpha = min(1.0, 2.0 * alpha)
            else:
                model.restore(snap)
                alpha *= 0.5
        if not moved:
            break
    return err, at(x), snap


def _bounds(arm: Arm, p_bounds, idx) -> tuple[np.ndarray, np.ndarray]:
    n = len(arm.channels)
    if p_bounds is None:
        lo, hi = np.zeros(n), np.full(n, arm.law.p_max)
    else:
        try:
            lo, hi = (np.broadcast_to(np.asarray(b, float), (n,)).copy() for b in p_bounds)
        except (TypeError, ValueError) as err:
            raise InputError(f'p_bounds must be (low, high) in Pa, each one number or one per '
                             f'channel {list(arm.channels)}; got {p_bounds!r}') from err
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo >= 0)
                and np.all(hi > lo)):
            raise InputError(f'p_bounds must satisfy 0 <= low < high (finite, Pa); got '
                             f'{p_bounds!r}')
    return lo[idx], hi[idx]


def _real(name, value, lo, hi, integer=False):
    ok = (isinstance(value, numbers.Integral if integer else numbers.Real)
          and not isinstance(value, (bool, np.bool_)) and math.isfinite(value)
          and lo <= value <= hi)
    if not ok:
        kind = 'an integer' if integer else 'a number'
        raise InputError(f'{name} must be {kind} in [{lo:g}, {hi:g}], got {value!r}')


def _checked(arm, target_tip, loads, channels, p_bounds, start, tol, max_starts, seed,
             steps, solve_tol):
    """Validate :func:`inverse`'s arguments (typed errors, as solve's)."""
    from .statics import TOL_RANGE
    if not isinstance(arm, Arm):
        raise InputError(f'arm must be an Arm, got {type(arm).__name__}')
    try:
        target = np.asarray(target_tip)
        good = target.dtype.kind in 'iuf' and target.shape == (3,)
        target = target.astype(float) if good else None
    except (TypeError, ValueError):
        good = False
    if not good or not np.all(np.isfinite(target)):
        raise InputError(f'target_tip must be 3 finite coordinates [m], got {target_tip!r}')
    reach = 1e3 * arm.length
    if np.abs(target).max() > reach:
        raise InputError(f'target_tip {target.tolist()} m lies more than {reach:g} m from the '
                         f'base (1000 arm lengths; the arm is {arm.length:g} m long)')
    _real('tol', tol, 1e-12, 1.0)
    _real('max_starts', max_starts, 1, 100, integer=True)
    _real('seed', seed, 0, 2 ** 63 - 1, integer=True)
    _real('steps', steps, 1, 2000, integer=True)
    _real('solve_tol', solve_tol, *TOL_RANGE)
    loads = Loads() if loads is None else loads
    if not isinstance(loads, Loads):
        raise InputError(f'loads must be a softarm_model.Loads, got {type(loads).__name__}')
    names = list(arm.channels)
    if channels is None:
        idx = np.arange(len(names))
    else:
        if isinstance(channels, (str, bytes)) or not isinstance(channels, (Sequence,
                                                                           np.ndarray)):
            raise InputError(f'channels must be a list of names of {names}; got '
                             f'{channels!r}')
        chans = [str(c) if isinstance(c, (str, np.str_)) else c for c in list(channels)]
        if (not chans or any(c not in names for c in chans)
                or len(set(map(repr, chans))) != len(chans)):
            raise InputError(f'channels must be distinct names of {names}; got {channels!r}')
        idx = np.array([names.index(c) for c in chans])
    prev_state = None
    if isinstance(start, InverseResult):
        base = np.asarray(start.pressures, float).copy()
    elif isinstance(start, ArmState):
        prev_state, base = start, np.asarray(start.pressures, float).copy()
    elif start is None:
        base = np.zeros(len(names))
    else:
        base = pressure_vector(arm, start)
    if base.shape != (len(names),) or np.any(base < 0) or np.any(base > arm.law.p_max):
        raise InputError(f'start pressures must be {len(names)} values in [0, p_max = '
                         f'{arm.law.p_max:g}] Pa, got {base.tolist()}')
    lo, hi = _bounds(arm, p_bounds, idx)
    if np.any(hi > arm.law.p_max):
        raise InputError(f'p_bounds high {hi.tolist()} Pa exceeds the law\'s p_max = '
                         f'{arm.law.p_max:g} Pa (its characterized range)')
    return target, loads, idx, base, prev_state, lo, hi


def inverse(arm: Arm, target_tip: ArrayLike, loads: Loads | None = None, *,
            channels: Sequence[str] | None = None, p_bounds: ArrayLike | None = None,
            start: InverseResult | ArmState | None = None,
            tol: float = TIP_TOL, max_starts: int = 8, seed: int = 0,
            steps: int = DEFAULT_STEPS, solve_tol: float = DEFAULT_TOL) -> InverseResult:
    """Pressures [Pa] that put the tip of ``arm`` at ``target_tip`` [m] (base frame).

    ``channels``: the channels to vary (default all); the others stay at ``start``'s
    pressures (or 0).  ``p_bounds``: (low, high) [Pa], default (0, p_max).  ``start``: an
    :class:`InverseResult` (tracking a path: warm start from its state), an
    :class:`ArmState`, or pressures (mapping or sequence).  ``tol`` [m]: reached when the
    tip is this close.  See the module docstring for the method.
    """
    t0 = time.perf_counter()
    target, loads, idx, base, prev_state, lo_user, hi = _checked(
        arm, target_tip, loads, channels, p_bounds, start, tol, max_starts, seed, steps,
        solve_tol)
    # The law's dF/dP vanishes at exactly 0 Pa in some regions (its kink there): a channel
    # at 0 would have a zero Jacobian column and never leave it.  1 Pa above the bound
    # moves the tip by about 1 um (the answer is reported at 0 Pa).
    lo = np.where(lo_user == 0.0, np.minimum(1.0, 1e-6 * hi), lo_user)
    base[idx] = np.clip(base[idx], lo, hi)
    rng = np.random.default_rng(seed)
    old: TipModel | _SolveModel | None = (start.model if isinstance(start, InverseResult)
                                          else None)
    reuse = (old is not None and old.arm is arm and old.loads == loads and old.steps == steps
             and old.tol == solve_tol)
    model = old if reuse and old is not None else _model(arm, loads, steps, solve_tol,
                                                         prev_state)
    ev0 = model.evaluations
    # Starts: the given one (tracking), then the library entries nearest the target.
    firsts = [(base[idx].copy(), model.snapshot())] if start is not None else []
    lib_p, lib_tip, lib_snap = _library(model, idx, base, lo, hi)
    near = (np.argsort(np.linalg.norm(lib_tip - target, axis=1)) if len(lib_tip)
            else np.zeros(0, int))
    firsts += [(lib_p[i], lib_snap[i]) for i in near[:max_starts]]
    best: tuple | None = None
    tries, message = 0, ''
    for k in range(max_starts):
        if k < len(firsts):
            x0, snap0 = firsts[k]
            if snap0 is not None:
                model.restore(snap0)
        else:
            x0 = rng.uniform(lo, hi)
        err, p, _it, msg, snap, tip, jac = _levenberg_marquardt(model, target, idx, base, x0,
                                                                lo, hi, tol)
        tries += 1
        if best is None or err < best[0]:
            best, message = (err, p, snap, tip, jac), msg
        if best[0] <= tol:
            break
    def at_zero(p):
        """Varied channels at the 1 Pa working bound of a 0 Pa bound are 0 Pa."""
        p = p.copy()
        p[idx] = np.where((lo_user == 0.0) & (p[idx] <= lo), 0.0, p[idx])
        return p
    assert best is not None                # max_starts >= 1: one start at least
    if not np.isfinite(best[0]):
        return InverseResult(pressures=at_zero(base), tip_error=float('inf'),
                             converged=False, reachable=False, starts=tries,
                             evaluations=model.evaluations - ev0,
                             time_s=time.perf_counter() - t0,
                             message='no equilibrium at any start',
                             status=Status.NO_EQUILIBRIUM)
    err, p, snap, tip, jac = best
    if err <= tol and np.linalg.matrix_rank(jac[:, idx], tol=1e-9 * np.abs(
            jac[:, idx]).max(initial=1.0)) < len(idx):
        # Redundant channels: of the pressures that reach the target, the least (cold) or
        # the nearest the start's (tracking).
        ref = base[idx] if start is not None else lo
        err, p, snap = _least_pressure(model, target, idx, base, p, tip, jac, lo, hi,
                                       0.1 * tol, ref, snap)
    p = at_zero(p)                         # tip moves ~1 um
    return InverseResult(pressures=p, tip_error=float(err), converged=message == 'converged',
                         reachable=bool(err <= tol), starts=tries,
                         evaluations=model.evaluations - ev0, time_s=time.perf_counter() - t0,
                         message=message, status=_MESSAGE_STATUS[message], model=model,
                         snapshot=snap)
