# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Unknown loads and biases from partial measurements: the MAP estimate, its covariance
and what the measurements can see.

:func:`estimate` fuses typed measurements (:mod:`~softarm_model.measurements`) with a
Gaussian prior on the unknowns and returns the maximum a posteriori estimate

    theta* = argmin  sum_i |L_i^-1 (z_i - h_i(theta))|^2 + |L_p^-1 (theta - mu)|^2

(``h_i``: measurement ``i`` predicted from the equilibrium :func:`~.statics.solve` finds
at ``theta``; ``L L^T`` the covariances), found by Levenberg-Marquardt, and its Laplace
covariance ``(H^T R^-1 H + P^-1)^-1`` at the solution.

Unknowns (SI, added to the known ``loads`` and pressures; the prior's default sigma):

==================== ===== ============================================= ===========
name                 size  meaning                                        prior sigma
==================== ===== ============================================= ===========
``tip_force``        3     a fixed-direction tip force, base frame [N]    1 N
``tip_moment``       3     a tip moment, base frame [N m]                 0.05 N m
``point_force:<k>``  3     a fixed-direction force at plate k [N]         1 N
``pressure_offset``  n_ch  true minus measured pressure per channel [Pa]  10 kPa
``force_scale``      1     the law's ``force_scale`` (mean: the arm's)    0.3
``gravity_direction`` 3    the base mounting's tilt: a rotation vector    0.5 rad
                           applied to ``loads.gravity`` [rad]
==================== ===== ============================================= ===========

The tip force and pressure columns of the Jacobian are the exact sensitivities of the
solved state (:mod:`~.sensitivity`); the others are central differences of
:func:`~.statics.solve`, warm from the state, solved to 1e-11 (their steps:
:data:`FD_STEPS`).  A trial that finds no equilibrium is a rejected step (the damping
grows), which is why the iteration is written here rather than handed to
``scipy.optimize.least_squares`` (it needs a residual everywhere).  Each solve starts from
the previous accepted state, so the estimate follows the branch the arm is on; the
result says which state that is and whether it is stable (``Estimate.state``).

:class:`LoadFilter` runs it over time: the previous posterior, widened by a random walk
of the unknowns, is the next prior, and the previous state the next start.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from . import measurements as ms
from ._check import integer, real
from ._types import ArrayLike, Pressures
from .design import Arm
from .errors import InputError
from .loads import Loads, PointForce
from .result import ArmState
from .sensitivity import _sensitivities
from .statics import DEFAULT_STEPS, DEFAULT_TOL, solve
from .status import Status

#: What ``estimate`` and ``LoadFilter.update`` take: one measurement or a sequence.
Measurements = ms.Measurement | Sequence[ms.Measurement]

__all__ = ['Prior', 'Observability', 'Residual', 'Estimate', 'estimate', 'LoadFilter',
           'DEFAULT_SIGMA', 'FD_STEPS', 'relative_process_noise']

#: The prior's default standard deviation per unknown (module docstring).
DEFAULT_SIGMA = {'tip_force': 1.0, 'tip_moment': 0.05, 'point_force': 1.0,
                 'pressure_offset': 10e3, 'force_scale': 0.3, 'gravity_direction': 0.5}
#: Central-difference steps of the columns without exact sensitivities (N m, N, 1, rad):
#: with the probes solved to 1e-11 N the columns carry a relative error of about 1e-6
#: (the probe's residual over the step's effect).
FD_STEPS = {'tip_moment': 1e-5, 'point_force': 1e-4, 'force_scale': 1e-5,
            'gravity_direction': 1e-5}
_FD_TOL = 1e-11
#: Levenberg-Marquardt: iterations at most and the first damping (Marquardt's scaling of
#: the Gauss-Newton matrix), inside a trust region on the largest step in prior sigmas:
#: RADIUS0 at first (from the prior, a step of about its width; a start at a weak prior's
#: mean is one of many loads that can put markers in place, and steps no wider than the
#: prior keep the search near it), RADIUS_MAX at most, and no trial below RADIUS_MIN.
MAX_ITER = 50
LAMBDA0 = 1e-3
RADIUS0 = 1.0
RADIUS_MAX = 10.0
RADIUS_MIN = 1e-9
#: Converged where a Gauss-Newton step would lower the cost (half the whitened chi^2)
#: by less than this: statistically nothing (chi^2 changes of 2e-6), and above the
#: rounding of a cost the solver's tolerance makes noisy (measured ~1e-9 on 1 mm
#: markers).
COST_TOL = 1e-6
#: :class:`LoadFilter`: a step whose actual cost reduction matched the Gauss-Newton
#: prediction to this fraction was taken in the model's linear range, and the convergence
#: test uses the step's own linearization (one step from the answer) instead of a new one
#: there; the instant's covariance and Jacobian are then those of that linearization (an
#: extended Kalman filter's convention; :func:`estimate` linearizes at its answer).
LINEAR_RHO = 0.05
#: The filter's stop: each instant is one of many, and a Gauss-Newton gain below this
#: moves chi^2 by 2e-3 (about 0.03 posterior sigma): one step after the start's
#: linearization is then usually enough (the spatial arm's updates: 3 solves -> 2).
FILTER_COST_TOL = 1e-3
#: A singular value of the whitened, prior-scaled measurement Jacobian below this
#: fraction of the largest is an unobservable direction (numerical rank); below 1 the
#: measurements say less about that direction than the prior does.
RANK_RTOL = 1e-8


@dataclass(frozen=True, eq=False)
class Prior:
    """A Gaussian prior over the stacked unknowns: ``mean`` (n,) and ``covariance`` (n, n),
    in the order and units of :attr:`Estimate.labels`."""

    mean: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True, eq=False)
class Observability:
    """What the measurements can see of the unknowns.

    ``singular_values``: of the whitened measurement Jacobian with its columns scaled by
    the prior's sigmas (1 = the measurements carry as much information as the prior);
    ``rank``: how many exceed :data:`RANK_RTOL` of the largest; ``condition``: largest over
    smallest (inf where rank-deficient); ``unobservable``: the directions no measurement
    sees, each a mapping label -> component (unit vector in prior-sigma units);
    ``prior_dominated``: directions seen less than the prior (singular value < 1)."""

    rank: int
    n_unknowns: int
    condition: float
    singular_values: np.ndarray
    unobservable: tuple
    prior_dominated: tuple

    @property
    def full(self) -> bool:
        return self.rank == self.n_unknowns


@dataclass(frozen=True, eq=False)
class Residual:
    """One measurement's fit: ``residual`` (measured - predicted, SI; rotations as a
    rotation vector [rad]), ``normalized`` (whitened by its covariance), ``chi2`` (its
    squared norm: about ``size`` on average where the model and covariance are right);
    ``measurement``: its index among those given (the gate may leave some out)."""

    kind: str
    plate: int
    residual: np.ndarray
    normalized: np.ndarray
    chi2: float
    measurement: int = -1          # its index in the measurements given


@dataclass(frozen=True, eq=False)
class Estimate:
    """The MAP estimate (module docstring).

    ``values``: unknown name -> array (SI); ``covariance`` (n, n) over ``labels`` (one
    label per component, e.g. ``'tip_force.x'``); ``state``: the fused
    :class:`~.result.ArmState` (its ``stable``, ``stability_index`` and ``snapped`` say
    which equilibrium it is); ``plate_covariance`` (n_plates, 6, 6): each plate's position
    [m^2] and small rotation [rad^2] covariance from the unknowns' (``tip_covariance``: the
    last plate's 3 x 3 position block); ``residuals``: per measurement; ``observability``;
    ``converged``, ``status`` (a :class:`~softarm_model.Status`: ``CONVERGED``,
    ``ITERATION_LIMIT``, ``NO_EQUILIBRIUM``, ``DAMPING_LIMIT``, ``PREDICTION_ONLY``) and
    ``message`` (the status with its detail), ``iterations``, ``evaluations`` (solves),
    ``cost`` (half the squared whitened residual, prior included), ``jacobian`` (n_meas,
    n): d(predicted)/d(unknowns) of the fused measurements; ``innovations``: with a gate,
    each given measurement's squared Mahalanobis distance under the prior, and
    ``rejected``: the indices of those not fused; ``note``: what else happened (a
    filter's restart from the prior).  Check ``converged`` before reading ``values``: a
    fit that stopped elsewhere (measurements in the wrong units, an arm with no
    equilibrium near them) still returns where it stopped.
    """

    values: Mapping[str, np.ndarray]
    covariance: np.ndarray
    labels: tuple
    state: ArmState
    plate_covariance: np.ndarray
    residuals: tuple
    observability: Observability
    converged: bool
    status: Status
    iterations: int
    evaluations: int
    cost: float
    jacobian: np.ndarray
    unknown: tuple
    vector: np.ndarray | None = dataclasses.field(repr=False, default=None)
    innovations: tuple = ()
    rejected: tuple = ()
    note: str = ''                 # e.g. a filter's restart from the prior
    message: str = ''              # the status with its detail ('no_equilibrium (...)')

    @property
    def tip_covariance(self) -> np.ndarray:
        return self.plate_covariance[-1, :3, :3]

    @property
    def sigma(self) -> Mapping[str, np.ndarray]:
        """Standard deviation per unknown (the covariance's diagonal, per name)."""
        sd = np.sqrt(np.diag(self.covariance))
        out, o = {}, 0
        for name, v in self.values.items():
            out[name] = sd[o:o + v.size].reshape(v.shape)
            o += v.size
        return out


# -- the unknowns ---------------------------------------------------------------------

class _Unknowns:
    """Layout of the stacked unknowns and how they act on the arm, loads and pressures."""

    def __init__(self, arm: Arm, loads: Loads, unknown):
        if isinstance(unknown, str):
            unknown = (unknown,)
        try:
            names = tuple(unknown)
        except TypeError:
            raise InputError(f'unknown must be a sequence of names, got {unknown!r}') from None
        if not names:
            raise InputError('unknown: name at least one unknown (' + _ALLOWED + ')')
        if len(set(names)) != len(names):
            raise InputError(f'unknown: each name once, got {names!r}')
        self.arm, self.loads, self.names = arm, loads, names
        self.slices: dict[str, slice] = {}
        labels: list[str] = []
        o = 0
        n_pl = arm.n_plates
        plates: dict = {}
        for name in names:
            kind, plate = _kind(name, n_pl)
            if kind == 'point_force':
                if plate in plates:
                    raise InputError(f'unknown {name!r} is plate {plate}, as '
                                     f'{plates[plate]!r} is: each plate once')
                if plate == n_pl - 1 and 'tip_force' in names:
                    raise InputError(f"unknown {name!r} is the tip plate: with 'tip_force' "
                                     'the same load twice (no measurement can split it)')
                plates[plate] = name
            if kind == 'gravity_direction' and (loads.gravity is None
                                                or not np.any(loads.gravity)):
                raise InputError("unknown 'gravity_direction' needs loads with non-zero "
                                 'gravity (the mounting tilts it)')
            if kind == 'force_scale' and not hasattr(arm.law, 'force_scale'):
                raise InputError(f"unknown 'force_scale': the arm's law "
                                 f'{type(arm.law).__name__} has none')
            size = len(arm.channels) if kind == 'pressure_offset' else (
                1 if kind == 'force_scale' else 3)
            self.slices[name] = slice(o, o + size)
            comps = (arm.channels if kind == 'pressure_offset' else
                     ('',) if kind == 'force_scale' else ('x', 'y', 'z'))
            labels += [f'{name}.{c}' if c else name for c in comps]
            o += size
        self.n = o
        self.labels = tuple(labels)
        self._applied: list = []

    def default_prior(self) -> Prior:
        mean, sd = np.zeros(self.n), np.zeros(self.n)
        for name, sl in self.slices.items():
            kind = name.split(':')[0]
            sd[sl] = DEFAULT_SIGMA[kind]
            if kind == 'force_scale':
                mean[sl] = self.arm.law.force_scale
        return Prior(mean, np.diag(sd ** 2))

    def bounds(self, p: np.ndarray):
        lo, hi = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        for name, sl in self.slices.items():
            if name == 'pressure_offset':      # the pressures stay in [0, p_max]
                lo[sl], hi[sl] = -p, self.arm.law.p_max - p
            elif name == 'force_scale':        # the law's accepted range
                lo[sl], hi[sl] = 0.2, 5.0
        return lo, hi

    def apply(self, theta: np.ndarray, p: np.ndarray):
        """(arm, pressures [Pa], loads) at ``theta`` (the last two kept: a solve and its
        linearization ask for the same point)."""
        key = (theta.tobytes(), p.tobytes())
        for k, got in self._applied:
            if k == key:
                return got
        got = self._apply(theta, p)
        self._applied = [(key, got)] + self._applied[:1]
        return got

    def _apply(self, theta: np.ndarray, p: np.ndarray):
        arm, loads, pr = self.arm, self.loads, p
        tip_force = np.array(loads.tip_force, float)
        tip_moment = np.array(loads.tip_moment, float)
        points = list(loads.point_forces)
        gravity = None if loads.gravity is None else np.array(loads.gravity, float)
        for name, sl in self.slices.items():
            v = theta[sl]
            kind, plate = _kind(name, arm.n_plates)
            if kind == 'tip_force':
                tip_force = tip_force + v
            elif kind == 'tip_moment':
                tip_moment = tip_moment + v
            elif kind == 'point_force':
                points.append(PointForce(plate, tuple(float(x) for x in v)))
            elif kind == 'pressure_offset':
                pr = p + v
            elif kind == 'force_scale':
                arm = dataclasses.replace(arm, law=dataclasses.replace(  # type: ignore[type-var]
                    arm.law, force_scale=float(v[0])))
            elif kind == 'gravity_direction':
                gravity = Rotation.from_rotvec(v).apply(np.array(loads.gravity, float))
        new = dataclasses.replace(
            loads, tip_force=tuple(tip_force.tolist()), tip_moment=tuple(tip_moment.tolist()),
            point_forces=tuple(points),
            gravity=None if gravity is None else tuple(gravity.tolist()))
        return arm, pr, new

    def gravity(self, theta) -> np.ndarray | None:
        """The unit gravity direction in the base frame at ``theta`` (None: no gravity)."""
        if self.loads.gravity is None:
            return None
        g = np.array(self.loads.gravity, float)
        sl = self.slices.get('gravity_direction')
        if sl is not None:
            g = Rotation.from_rotvec(theta[sl]).apply(g)
        n = float(np.linalg.norm(g))
        return g / n if n > 0 else None

    def dgravity(self, theta) -> np.ndarray | None:
        """d(unit gravity)/d(theta) (3, n): central differences of the rotation (exact to
        rounding at 1e-7 rad), zero outside the mounting's columns."""
        sl = self.slices.get('gravity_direction')
        if sl is None:
            return None
        d = np.zeros((3, self.n))
        h = 1e-7
        for j in range(sl.start, sl.stop):
            a, b = theta.copy(), theta.copy()
            a[j] += h
            b[j] -= h
            ga, gb = self.gravity(a), self.gravity(b)
            assert ga is not None and gb is not None      # a mounting unknown needs gravity
            d[:, j] = (ga - gb) / (2 * h)
        return d


_ALLOWED = ("'tip_force', 'tip_moment', 'point_force:<plate>', 'pressure_offset', "
            "'force_scale', 'gravity_direction'")


def relative_process_noise(unknown: Sequence[str], fraction: float) -> dict:
    """Process noise per unknown as ``fraction`` of its default prior sigma per sqrt(s)
    (:data:`DEFAULT_SIGMA`: 0.01 gives 0.01 N/sqrt(s) to a tip force, 100 Pa/sqrt(s) to a
    pressure offset), for :class:`LoadFilter`'s ``process_noise``."""
    f = real(fraction, 'process noise fraction', lo=0.0, hi=1e3, unit='prior sigma/sqrt(s)')
    names = (unknown,) if isinstance(unknown, str) else tuple(unknown)
    return {n: f * DEFAULT_SIGMA[str(n).split(':')[0]] for n in names
            if str(n).split(':')[0] in DEFAULT_SIGMA}


def _kind(name, n_plates: int):
    if not isinstance(name, str):
        raise InputError(f'unknown names are strings ({_ALLOWED}), got {name!r}')
    if name.startswith('point_force:'):
        tail = name.split(':', 1)[1]
        try:
            k = int(tail)
        except ValueError:
            raise InputError(f"unknown {name!r}: 'point_force:<plate>' takes a plate "
                             f'index, got {tail!r}') from None
        if tail != tail.strip() or not -n_plates <= k < n_plates:
            raise InputError(f'unknown {name!r}: a plate index in [{-n_plates}, '
                             f'{n_plates - 1}] for an arm of {n_plates} plates')
        k %= n_plates
        if k == 0:
            raise InputError(f'unknown {name!r}: plate 0 is the clamped base (a force there '
                             'moves nothing)')
        return 'point_force', k
    if name not in DEFAULT_SIGMA or name == 'point_force':
        raise InputError(f'unknown {name!r} is not one of {_ALLOWED}')
    return name, None


# -- the prior ------------------------------------------------------------------------

def _prior(prior, unk: _Unknowns) -> Prior:
    """The prior over the stacked unknowns: None (defaults), a :class:`Prior` (or a
    (mean, covariance) pair) over all of them, or a mapping name -> (mean, covariance)
    or name -> sigma for some (the rest default)."""
    base = unk.default_prior()
    if prior is None:
        return base
    if isinstance(prior, Prior) or (isinstance(prior, tuple) and len(prior) == 2
                                    and not isinstance(prior[0], str)):
        mean, cov = (prior.mean, prior.covariance) if isinstance(prior, Prior) else prior
        mean = ms._vector(mean, unk.n, 'prior.mean', 'SI units of each unknown')
        cov = ms._covariance(cov, unk.n, 'prior.covariance', 'SI units squared')
        return Prior(np.array(mean), np.array(cov))
    if not isinstance(prior, Mapping):
        raise InputError(f'prior must be a Prior, a (mean, covariance) pair or a mapping '
                         f'name -> (mean, covariance) or sigma, got {type(prior).__name__}')
    mean, cov = base.mean.copy(), base.covariance.copy()
    for name, value in prior.items():
        sl = unk.slices.get(name)
        if sl is None:
            raise InputError(f'prior names {name!r}, which is not among the unknowns '
                             f'{unk.names!r}')
        n = sl.stop - sl.start
        if isinstance(value, tuple) and len(value) == 2:
            m = ms._vector(np.reshape(value[0], -1), n, f'prior[{name!r}] mean', 'SI')
            c = ms._covariance(value[1], n, f'prior[{name!r}] covariance', 'SI squared')
        else:
            s = real(value, f'prior[{name!r}] sigma', lo=0.0, lo_open=True, hi=1e15)
            m, c = mean[sl], np.eye(n) * s * s
        mean[sl] = m
        cov[sl, sl] = c
    cov = ms._covariance(cov, unk.n, 'prior (assembled from the mapping and the defaults)',
                         'SI units squared')
    return Prior(mean, np.array(cov))


# -- one evaluation -------------------------------------------------------------------

class _Model:
    """The measurements predicted at theta: solves, residuals and their Jacobian."""

    def __init__(self, unk, p, meas, steps, tol, allow_unstable):
        self.unk, self.p, self.meas = unk, p, meas
        self.steps, self.tol, self.allow_unstable = steps, tol, allow_unstable
        self.whiten = [ms.whitener(m.covariance, f'{m.kind}.covariance') for m in meas]
        self.counter = [0]          # solves, shared with the models keep() makes
        self._last = None

    @property
    def solves(self) -> int:
        return self.counter[0]

    def solve(self, theta, start):
        arm, p, loads = self.unk.apply(theta, self.p)
        self.counter[0] += 1
        st = solve(arm, p, loads, start=start, steps=self.steps, tol=self.tol,
                   allow_unstable=self.allow_unstable)
        return st if st.converged else None

    def residual(self, theta, state):
        g = self.unk.gravity(theta)
        return [m.residual(state, g) for m in self.meas]

    def whitened(self, res) -> np.ndarray:
        return np.concatenate([w @ r for w, r in zip(self.whiten, res)] + [np.zeros(0)])

    def plate_derivatives(self, theta, state):
        """d(plate positions), d(plate rotations) / d(theta): (n_pl, 3, n) each."""
        unk = self.unk
        arm, p, loads = unk.apply(theta, self.p)
        n_pl = arm.n_plates
        dpos, drot = np.zeros((n_pl, 3, unk.n)), np.zeros((n_pl, 3, unk.n))
        exact = [nm for nm in unk.names if nm in ('tip_force', 'pressure_offset')]
        if exact:
            sens = None
            try:
                sens = _sensitivities(arm, state, loads, steps=self.steps, tol=self.tol,
                                      forces='tip_force' in exact)
            except InputError:
                pass
            ok = sens is not None and sens.plate_rotation is not None
            for nm in exact:
                sl = unk.slices[nm]
                a, b = ((sens.plates_force, sens.plate_rotation_force) if nm == 'tip_force'
                        else (sens.plates, sens.plate_rotation)) if ok else (None, None)
                if ok and np.isfinite(a).all() and np.isfinite(b).all():
                    dpos[:, :, sl], drot[:, :, sl] = a, b
                else:                                  # no exact columns: differences
                    self._differences(theta, state, sl, dpos, drot, 1e-4 if nm == 'tip_force'
                                      else 10.0)
        for nm, sl in unk.slices.items():
            if nm in ('tip_force', 'pressure_offset'):
                continue
            self._differences(theta, state, sl, dpos, drot, FD_STEPS[nm.split(':')[0]])
        return dpos, drot

    def _differences(self, theta, state, sl, dpos, drot, h):
        lo, hi = self.unk.bounds(self.p)
        for j in range(sl.start, sl.stop):
            a, b = theta.copy(), theta.copy()
            a[j] = min(theta[j] + h, hi[j])
            b[j] = max(theta[j] - h, lo[j])
            sa, sb = self._probe(a, state), self._probe(b, state)
            if sa is None or sb is None:
                raise _NoColumn(self.unk.labels[j])
            span = a[j] - b[j]
            dpos[:, :, j] = (sa.plate_positions - sb.plate_positions) / span
            ra = sa.rotations[sa.plate_index]
            rb = sb.rotations[sb.plate_index]
            r0 = state.rotations[state.plate_index]
            for k in range(len(r0)):
                d = Rotation.from_matrix(ra[k] @ rb[k].T).as_rotvec()
                drot[k, :, j] = d / span

    def _probe(self, theta, state):
        arm, p, loads = self.unk.apply(theta, self.p)
        self.counter[0] += 1
        st = solve(arm, p, loads, start=state, steps=self.steps, tol=min(self.tol, _FD_TOL),
                   continuation=False, bend_plane=state.bend_plane
                   if state.bend_plane in ('fixed', 'free') and not arm.planar else None)
        return st if st.converged else None

    def jacobian(self, theta, state):
        """(d(predicted measurements)/d(theta) stacked (n_meas, n), d(plate positions),
        d(plate rotations)); the plate derivatives of the last point are kept (the
        result and the gate reuse them)."""
        key = theta.tobytes()
        last = self._last                  # (theta, the state itself: no id reuse, ...)
        if last is not None and last[0] == key and last[1] is state:
            dpos, drot = last[2]
        else:
            dpos, drot = self.plate_derivatives(theta, state)
            self._last = (key, state, (dpos, drot))
        g, dg = self.unk.gravity(theta), self.unk.dgravity(theta)
        rows = [m.jacobian(state, dpos, drot, g, dg) for m in self.meas]
        jac = np.vstack(rows) if rows else np.zeros((0, self.unk.n))
        return jac, dpos, drot

    def keep(self, kept) -> _Model:
        """This model with only the measurements ``kept`` (indices); caches carried."""
        other = _Model(self.unk, self.p, tuple(self.meas[i] for i in kept), self.steps,
                       self.tol, self.allow_unstable)
        other.counter, other._last = self.counter, self._last
        return other


class _NoColumn(Exception):
    pass


# -- the estimate ---------------------------------------------------------------------

def estimate(arm: Arm, pressures: Pressures, measurements: Measurements, *,
             loads: Loads | None = None, unknown: Sequence[str] = ('tip_force',),
             prior: Prior | Mapping | None = None, start: ArmState | None = None,
             initial: ArrayLike | None = None,
             steps: int = DEFAULT_STEPS, tol: float = DEFAULT_TOL, max_iter: int = MAX_ITER,
             allow_unstable: bool = False, gate: float | None = None,
             cost_tol: float = COST_TOL, _allow_empty: bool = False,
             _relinearize: bool = True) -> Estimate:
    """The MAP estimate of the ``unknown`` quantities from ``measurements`` (module
    docstring).

    ``pressures``: the measured channel pressures [Pa] (mapping or sequence);
    ``measurements``: :class:`~.measurements.TipPosition`, ``PlatePosition``,
    ``PlatePose`` or ``PlateGravity`` objects; ``loads``: the known loads (the unknown
    ones add to them); ``prior``: None (zero mean, :data:`DEFAULT_SIGMA`), a
    :class:`Prior` over the stacked unknowns, or a mapping name -> sigma or (mean,
    covariance); ``start``: an :class:`~.result.ArmState` to warm-start the first solve
    from (the branch to follow); ``initial``: the unknowns to start from (default: the
    prior mean); ``max_iter``: Levenberg-Marquardt iterations at most; ``gate``: a
    probability (e.g. 0.999): the fit's data are tested against the prior by twice its
    MAP cost (the squared Mahalanobis distance of the innovation, r^T (H P H^T + R)^-1 r,
    for linear models; here without linearizing at the prior mean), and while that lies
    beyond chi^2's quantile for their size, the measurement that fits worst is left out
    and the rest refitted (``Estimate.rejected``, ``Estimate.innovations``: the distance
    of the fit each was tested in).  Where none is fused the result is the prior's
    prediction (``status`` ``PREDICTION_ONLY``).  ``cost_tol``: the stop
    (:data:`COST_TOL`; smaller needs a ``tol`` whose cost rounding is below it).
    """
    from .statics import pressure_vector
    if not isinstance(arm, Arm):
        raise InputError(f'arm must be an Arm, got {type(arm).__name__}')
    loads = Loads() if loads is None else loads
    if not isinstance(loads, Loads):
        raise InputError(f'loads must be a Loads, got {type(loads).__name__}')
    steps = integer(steps, 'steps', lo=1, hi=100000)
    tol = real(tol, 'tol', lo=0.0, lo_open=True, hi=1e-2, unit='N')
    p = np.asarray(pressure_vector(arm, pressures), float)
    unk = _Unknowns(arm, loads, unknown)
    gravity0 = unk.gravity(np.zeros(unk.n)) if loads.gravity is not None else None
    meas = ms.check_all(measurements, arm.n_plates, gravity0, allow_empty=_allow_empty)
    pr = _prior(prior, unk)
    max_iter = integer(max_iter, 'max_iter', lo=1, hi=1000)
    gate = None if gate is None else real(gate, 'gate', lo=0.0, hi=1.0, lo_open=True)
    cost_tol = real(cost_tol, 'cost_tol', lo=0.0, lo_open=True, hi=1.0)
    lo, hi = unk.bounds(p)
    theta = pr.mean.copy() if initial is None else np.array(
        ms._vector(initial, unk.n, 'initial', 'SI units of each unknown'))
    theta = np.clip(theta, lo, hi)
    lp = ms.whitener(pr.covariance, 'prior.covariance')
    model = _Model(unk, p, meas, steps, tol, allow_unstable)
    state = model.solve(theta, start)
    if state is None:
        raise InputError('estimate: no equilibrium at the initial unknowns '
                         f'{dict(zip(unk.labels, theta.tolist()))}')
    fit = _Fit(model, pr, lp, lo, hi, max_iter, cost_tol, _relinearize)
    kept = list(range(len(meas)))
    stats: list[float | None] = [None] * len(meas)
    while True:
        sub = model.keep(kept) if len(kept) < len(meas) else model
        if not sub.meas:
            got = _result(unk, sub, pr, lp, theta, state, sub.jacobian(theta, state),
                          'prediction_only', 0, 0.5 * float(
                              (lp @ (theta - pr.mean)) @ (lp @ (theta - pr.mean))))
            got = dataclasses.replace(got, converged=True)
            break
        end = fit.run(sub, theta, state)
        d2 = 2.0 * end.cost
        dof = sum(m.size for m in sub.meas)
        for i in kept:
            stats[i] = d2
        if gate is None or not d2 > _chi2(gate, dof):
            got = _result(unk, sub, pr, lp, end.theta, end.state, end.lin, end.status,
                          end.iterations, end.cost)
            break
        # the worst fit of the kept measurements leaves; the rest start from the prior
        res = sub.residual(end.theta, end.state)
        worst = max(range(len(kept)), key=lambda j: float(
            (sub.whiten[j] @ res[j]) @ (sub.whiten[j] @ res[j])) / sub.meas[j].size)
        kept.pop(worst)
    got = dataclasses.replace(got, evaluations=model.solves, residuals=tuple(
        dataclasses.replace(r, measurement=kept[j]) for j, r in enumerate(got.residuals)))
    if gate is None:
        return got
    return dataclasses.replace(got, innovations=tuple(stats),
                               rejected=tuple(i for i in range(len(meas)) if i not in kept))


@dataclass
class _End:
    theta: np.ndarray
    state: object
    cost: float
    lin: tuple
    status: str
    iterations: int


class _Fit:
    """The bounded Levenberg-Marquardt iteration in a trust region (module docstring)."""

    def __init__(self, model, pr, lp, lo, hi, max_iter, cost_tol, relinearize=True):
        self.relinearize = relinearize
        self.pr, self.lp, self.lo, self.hi = pr, lp, lo, hi
        self.max_iter, self.cost_tol = max_iter, cost_tol
        self.sd = np.sqrt(np.diag(pr.covariance))

    def cost_of(self, model, th, st):
        e = np.concatenate([model.whitened(model.residual(th, st)),
                            self.lp @ (th - self.pr.mean)])
        c = 0.5 * float(e @ e)
        if not np.isfinite(c):
            raise InputError('estimate: a measurement lies beyond any equilibrium (its '
                             'whitened residual is not finite): check its units (m) and '
                             'covariance')
        return c, e

    def run(self, model, theta, state) -> _End:
        lo, hi, sd, lp = self.lo, self.hi, self.sd, self.lp
        cost, e = self.cost_of(model, theta, state)
        lam, radius, status, it = LAMBDA0, RADIUS0, 'iteration_limit', 0
        good = None                                    # (theta, state, lin) last linearized
        for it in range(1, self.max_iter + 1):
            try:
                lin = model.jacobian(theta, state)
            except _NoColumn as err:
                status = f'no_equilibrium (no column for {err})'
                break
            good = (theta, state, lin, cost)
            a = np.vstack([_whitened_jacobian(model, lin[0]), -lp])   # d(e)/d(theta) = -a
            g = a.T @ e                                  # descent: a^T a d = a^T e
            hess = a.T @ a
            free = _free(theta, g, lo, hi)
            if _predicted(g, hess, _step(hess, g, 0.0, free)) < self.cost_tol:
                status = 'converged'             # Gauss-Newton has nothing left to gain
                break
            accepted = False
            while radius >= RADIUS_MIN:
                d = _step(hess, g, lam, free)
                big = float(np.max(np.abs(d / sd)))
                if big > radius:
                    d *= radius / big
                trial = np.clip(theta + d, lo, hi)
                d = trial - theta
                st = model.solve(trial, state)
                if st is not None:
                    c, e_t = self.cost_of(model, trial, st)
                    if c < cost:
                        accepted = True
                        break
                lam, radius = lam * 4.0, radius * 0.25
            if not accepted:
                status = 'damping_limit'
                break
            rho = (cost - c) / max(_predicted(g, hess, d), 1e-300)
            if rho > 0.75:
                lam, radius = max(lam / 3.0, 1e-12), min(max(radius, 2.0 * big), RADIUS_MAX)
            elif rho < 0.25:
                lam, radius = lam * 2.0, radius * 0.5
            theta, state, e, cost = trial, st, e_t, c
            if not self.relinearize and abs(rho - 1.0) <= LINEAR_RHO:
                # The model was linear across the step (it predicted the cost to
                # LINEAR_RHO): a Gauss-Newton step from here on the same linearization
                # says what is left; below cost_tol, stop without linearizing again.
                g2 = a.T @ e
                free2 = _free(theta, g2, lo, hi)
                if _predicted(g2, hess, _step(hess, g2, 0.0, free2)) < self.cost_tol:
                    good = (theta, state, lin, cost)
                    status = 'converged'
                    break
        else:
            good = None                              # the last step's point is not linearized
        if good is None or (good[0] is not theta):
            try:
                good = (theta, state, model.jacobian(theta, state), cost)
            except _NoColumn as err:
                if good is None:
                    raise InputError(f'estimate: no equilibrium next to the state reached '
                                     f'along {err}: nothing to linearize (at or near a fold, '
                                     'or a direction the bend plane cannot carry)') from None
                status = f'no_equilibrium (no column for {err}; the last linearized point)'
        return _End(good[0], good[1], good[3], good[2], status, it)


@functools.lru_cache(maxsize=256)
def _chi2(prob: float, dof: int) -> float:
    """chi^2's ``prob`` quantile for ``dof`` degrees of freedom (cached: scipy's costs
    0.2 ms a call, a filter asks for the same few)."""
    from scipy.stats import chi2
    return float(chi2.ppf(prob, dof))


def _whitened_jacobian(model, jac) -> np.ndarray:
    """The whitened measurement rows of d(predicted)/d(theta)."""
    rows, o = [np.zeros((0, jac.shape[1]))], 0
    for m, w in zip(model.meas, model.whiten):
        rows.append(w @ jac[o:o + m.size])
        o += m.size
    return np.vstack(rows)


def _free(theta, g, lo, hi) -> np.ndarray:
    """The unknowns free to move: not at a bound that the descent direction ``g``
    pushes against (the active set of a bounded Gauss-Newton step)."""
    return ~(((theta <= lo) & (g < 0.0)) | ((theta >= hi) & (g > 0.0)))


def _step(hess, g, lam, free) -> np.ndarray:
    """The damped Gauss-Newton step (Marquardt's scaling) on the free unknowns."""
    d = np.zeros(len(g))
    if free.any():
        h = hess[np.ix_(free, free)]
        m = h + lam * np.diag(np.diag(h) + 1e-300)
        try:
            d[free] = np.linalg.solve(m, g[free])
        except np.linalg.LinAlgError:
            d[free] = np.linalg.lstsq(m, g[free], rcond=None)[0]
    return d


def _predicted(g, hess, d) -> float:
    """The cost reduction the Gauss-Newton model predicts for the step ``d``."""
    return float(g @ d - 0.5 * d @ hess @ d)


def _result(unk, model, pr, lp, theta, state, lin, status, it, cost) -> Estimate:
    jac, dpos, drot = lin
    a_meas = _whitened_jacobian(model, jac)
    a = np.vstack([a_meas, lp])
    info = a.T @ a
    try:
        cov = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(info)
    cov = 0.5 * (cov + cov.T)
    gmat = np.concatenate([dpos, drot], axis=1)                  # (n_pl, 6, n)
    plate_cov = np.einsum('kin,nm,kjm->kij', gmat, cov, gmat)
    res = model.residual(theta, state)
    residuals = tuple(
        ms_res(m, r, w) for m, r, w in zip(model.meas, res, model.whiten))
    values = {}
    for name in unk.names:
        sl = unk.slices[name]
        v = theta[sl].copy()
        v.setflags(write=False)
        values[name] = v
    return Estimate(values=values, covariance=cov, labels=unk.labels, state=state,
                    plate_covariance=plate_cov, residuals=residuals,
                    observability=_observability(a_meas, pr, unk.labels),
                    converged=status == 'converged', status=Status.of(status),
                    message=status, iterations=it,
                    evaluations=model.solves, cost=cost, jacobian=jac, unknown=unk.names,
                    vector=theta.copy())


def ms_res(m, r, w) -> Residual:
    z = w @ r
    return Residual(m.kind, m.plate, r, z, float(z @ z))


def _observability(a_meas, pr: Prior, labels) -> Observability:
    sd = np.sqrt(np.diag(pr.covariance))
    m = a_meas * sd[None, :]
    try:
        _u, s, vt = np.linalg.svd(m, full_matrices=True)
    except np.linalg.LinAlgError:          # not converging: the eigenvectors of m^T m
        w, v = np.linalg.eigh(m.T @ m)
        s, vt = np.sqrt(np.clip(w[::-1], 0.0, None))[:min(m.shape)], v[:, ::-1].T
    n = m.shape[1]
    sv = np.zeros(n)
    sv[:len(s)] = s
    top = float(sv.max()) if n else 0.0
    rank = int(np.sum(sv > RANK_RTOL * top)) if top > 0 else 0
    cond = top / float(sv.min()) if sv.min() > 0 else math.inf

    def direction(v):
        return {lab: float(c) for lab, c in zip(labels, v) if abs(c) > 1e-6}
    unobs = tuple(direction(vt[i]) for i in range(n) if not sv[i] > RANK_RTOL * top)
    weak = tuple(direction(vt[i]) for i in range(n) if sv[i] < 1.0
                 and sv[i] > RANK_RTOL * top)
    return Observability(rank, n, cond, sv, unobs, weak)


# -- over time ------------------------------------------------------------------------

class LoadFilter:
    """:func:`estimate` over time (module docstring).

    ``process_noise``: mapping name -> sigma per sqrt(second) of the random walk of that
    unknown (SI units / sqrt(s); default: 1 % of its prior sigma per sqrt(s));
    ``time_constants``: mapping name -> tau [s] for unknowns that relax back to the
    prior instead (first-order Gauss-Markov: mean and covariance return to the prior's
    with time constant tau); ``gate``: the outlier gate of :func:`estimate` (0.999 by
    default: a measurement beyond chi^2's 99.9 % quantile under the prediction is not
    fused; None fuses everything); ``restart_after``: that many consecutive instants
    whose every measurement the gate refused mean the unknowns changed beyond what the
    belief allows (a load put on or taken off, not an outlier): the belief restarts from
    the prior there (``Estimate.status`` then says so; None: never); the other arguments
    are :func:`estimate`'s.

    :meth:`update` takes the stamp ``t`` [s] of the pressures and measurements
    (non-decreasing), the measured pressures [Pa] and the measurements of that instant
    (none: the prediction alone).  Measurements arriving at their own rates are fused at
    their own stamps: call :meth:`update` with each as it comes, with the pressures
    latest at its stamp.

    It is an iterated extended Kalman filter: each instant is relinearized until its MAP
    (where a step lands in the model's linear range, :data:`LINEAR_RHO`, the step's own
    linearization serves for the stop and the covariance), past ones are not.  Where the
    compliance changes much across the estimates' spread its covariance is optimistic
    (the spatial arm, 2 mm markers, prior 0.3 N: 30 % narrower than the linear posterior
    after 25 samples; 0.5 mm markers: within 2 %).
    """

    def __init__(self, arm: Arm, *, unknown=('tip_force',), loads: Loads | None = None,
                 prior=None, process_noise: Mapping[str, float] | None = None,
                 time_constants: Mapping[str, float] | None = None,
                 gate: float | None = 0.999, restart_after: int | None = 3,
                 steps: int = DEFAULT_STEPS, tol: float = DEFAULT_TOL,
                 max_iter: int = MAX_ITER, cost_tol: float = FILTER_COST_TOL):
        if not isinstance(arm, Arm):
            raise InputError(f'arm must be an Arm, got {type(arm).__name__}')
        loads = Loads() if loads is None else loads
        if not isinstance(loads, Loads):
            raise InputError(f'loads must be a Loads, got {type(loads).__name__}')
        for what, mapping in (('process_noise', process_noise),
                              ('time_constants', time_constants)):
            if mapping is not None and not isinstance(mapping, Mapping):
                raise InputError(f'{what} must be a mapping unknown name -> value, got '
                                 f'{type(mapping).__name__}')
        self.arm, self.loads = arm, loads
        self._unk = _Unknowns(arm, self.loads, unknown)
        self.unknown = self._unk.names
        self.labels = self._unk.labels              # one per component, as Estimate's
        self._prior0 = _prior(prior, self._unk)
        n = self._unk.n
        q = np.diag(self._prior0.covariance) * 1e-4
        self._tau = np.full(n, np.inf)
        for what, mapping in (('process_noise', process_noise),
                              ('time_constants', time_constants)):
            for name, value in (mapping or {}).items():
                sl = self._unk.slices.get(name)
                if sl is None:
                    raise InputError(f'{what} names {name!r}, which is not among the '
                                     f'unknowns {self.unknown!r}')
                if what == 'process_noise':
                    q[sl] = real(value, f'process_noise[{name!r}]', lo=0.0) ** 2
                else:
                    self._tau[sl] = real(value, f'time_constants[{name!r}]', lo=0.0,
                                         lo_open=True, unit='s')
        self._q = q
        self.gate = None if gate is None else real(gate, 'gate', lo=0.0, hi=1.0,
                                                   lo_open=True)
        self.restart_after = None if restart_after is None else integer(
            restart_after, 'restart_after', lo=1, hi=10 ** 6)
        self._opts: dict[str, Any] = dict(steps=integer(steps, 'steps', lo=1, hi=100000),
                          tol=real(tol, 'tol', lo=0.0, lo_open=True, hi=1e-2, unit='N'),
                          max_iter=integer(max_iter, 'max_iter', lo=1, hi=1000),
                          cost_tol=real(cost_tol, 'cost_tol', lo=0.0, lo_open=True, hi=1.0))
        self.reset()

    def reset(self) -> None:
        """Back to the prior and a cold start."""
        self.t: float | None = None
        self.last: Estimate | None = None
        self._belief = self._prior0
        self._refused = 0           # consecutive instants the gate refused entirely
        self.restarts = 0

    def predict(self, t: float) -> Prior:
        """The belief over the unknowns at ``t`` [s] before its measurements."""
        t = real(t, 't', unit='s')
        pr = self._belief
        if self.t is None or t == self.t:
            return pr
        if t < self.t:
            raise InputError(f't={t} s is before the last update ({self.t} s): no prediction '
                             'backwards in time')
        dt = t - self.t
        p0 = self._prior0
        a = np.exp(-dt / self._tau)                       # 1 for random walks
        walk = np.isinf(self._tau)
        mean = p0.mean + a * (pr.mean - p0.mean)
        cov = a[:, None] * pr.covariance * a[None, :]
        # back towards the prior: s P0 s with s = sqrt(1 - a^2) (positive semi-definite
        # for any mix of time constants and walks; (1 - a^2) P0 where all share one tau)
        s = np.sqrt(1.0 - a * a)
        cov += s[:, None] * p0.covariance * s[None, :]
        cov += np.diag(np.where(walk, self._q * dt, 0.0))
        return Prior(mean, 0.5 * (cov + cov.T))

    def peek(self, t: float, pressures: Pressures, loads: Loads | None = None) -> Estimate:
        """The prediction at ``t`` [s] and these inputs, the filter unchanged (its time
        stays: measurements stamped before ``t`` may still come)."""
        pr = self.predict(t)
        start = None if self.last is None else self.last.state
        return estimate(self.arm, pressures, (), loads=self.loads if loads is None else loads,
                        unknown=self.unknown, prior=pr, start=start, initial=pr.mean,
                        _allow_empty=True, _relinearize=False, **self._opts)

    def update(self, t: float, pressures: Pressures, measurements: Measurements = (),
               loads: Loads | None = None) -> Estimate:
        """One instant (class docstring); ``loads``: the known loads at ``t`` where they
        changed (default: the filter's)."""
        t = real(t, 't', unit='s')
        if loads is not None:
            if not isinstance(loads, Loads):
                raise InputError(f'loads must be a Loads, got {type(loads).__name__}')
            self.loads = loads
        if self.t is not None and t < self.t:
            raise InputError(f't={t} s is before the last update ({self.t} s): stamps must '
                             'not go backwards')
        pr = self.predict(t)
        start = None if self.last is None else self.last.state
        got = estimate(self.arm, pressures, measurements, loads=self.loads,
                       unknown=self.unknown, prior=pr, start=start, initial=pr.mean,
                       gate=self.gate, _allow_empty=True, _relinearize=False, **self._opts)
        if got.innovations:         # an instant with measurements: refused or not
            refused = len(got.rejected) == len(got.innovations)
            self._refused = self._refused + 1 if refused else 0
        if self.restart_after is not None and self._refused >= self.restart_after:
            self._refused, self.restarts = 0, self.restarts + 1
            got = estimate(self.arm, pressures, measurements, loads=self.loads,
                           unknown=self.unknown, prior=self._prior0, start=start,
                           gate=None, **self._opts)
            got = dataclasses.replace(got, note=f'restarted from the prior: '
                                      f'{self.restart_after} instants refused by the gate')
        self.t, self.last = t, got
        assert got.vector is not None                 # every estimate carries its vector
        self._belief = Prior(got.vector.copy(), got.covariance.copy())
        return got
