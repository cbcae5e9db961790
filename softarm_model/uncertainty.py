# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Tip and plate uncertainty from sensor noise, to first order (the exact sensitivities).

``Sigma_tip = J_p diag(var_p) J_p^T + J_F Sigma_F J_F^T`` with ``J_p`` [m/Pa] and ``J_F``
[m/N] from :mod:`~softarm_model.sensitivity`.  First order is only as good as the shape is
linear over the noise: each result is checked by solves at +-2 sigma along every
direction of the pressure noise (the right singular vectors of ``J_p diag(sigma_p)``, a
basis of the noise's whole space, the directions that barely move the tip included), and
near a fold (a solve fails, or the response departs from the linear one by more than 30 %
of the noise's whole 2 sigma tip spread) ``first_order`` is False and ``note`` says where.
``probed`` holds the pressure offsets tried.
"""
from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .errors import InputError

if TYPE_CHECKING:
    from .result import ArmState

__all__ = ['TipCovariance', 'tip_covariance']

# Departure from the linear response at 2 sigma along one noise direction, relative to the
# whole 2 sigma tip spread 2 sqrt(sum s_k^2) (s_k: singular values of J_p diag(sigma_p)),
# that voids first order: for a quadratic response a departure d (so measured) adds about
# d^2 / 2 of the linear variance, so 0.3 keeps the covariance within ~5 % per direction
# (the 10 % the Monte Carlo check allows).  Measured against the whole spread, not the
# direction's own response: a direction that barely moves the tip to first order can still
# move it far to second order (planar_30mm at (10, 70) kPa, gravity and 0.02 N sideways:
# 9.7 mm at 2 sigma along the minor direction, whose linear response is 2.6 mm).
NONLINEAR = 0.30


@dataclass(frozen=True, eq=False)
class TipCovariance:
    """First-order covariances in the base frame.

    ``tip`` (3, 3) [m^2]; ``plates`` (n_plates, 3, 3) [m^2]; ``tip_rotation`` (3, 3)
    [rad^2] of the tip plate's small rotation vector; ``tip_pose`` (6, 6): position then
    rotation, the layout of ``geometry_msgs/PoseWithCovariance``.  ``first_order``: the
    linear model held over +-2 sigma (else ``note`` says where it failed);
    ``nonlinearity``: the measured relative departure.
    """

    tip: np.ndarray
    plates: np.ndarray
    tip_rotation: np.ndarray
    tip_pose: np.ndarray
    first_order: bool
    nonlinearity: float
    note: str = ''
    probed: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def tip_sigma(self) -> np.ndarray:
        """(3,) standard deviations of the tip position [m]."""
        return np.sqrt(np.clip(np.diag(self.tip), 0.0, None))


def _variances(value, n: int) -> np.ndarray:
    try:
        if isinstance(value, (bool, np.bool_)):
            raise TypeError
        v = np.full(n, float(value)) if isinstance(value, numbers.Real) else np.asarray(value)
        if v.dtype.kind not in 'iuf':
            raise TypeError
        v = v.astype(float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise InputError(f'pressure_variance must be one finite number >= 0 or {n} of them '
                         f'[Pa^2], got {value!r}')
    return v


def tip_covariance(state: ArmState, pressure_variance: ArrayLike,
                   load_covariance: np.ndarray | None = None, *,
                   check: bool = True) -> TipCovariance:
    """First-order covariance of the tip (and plates) of ``state``.

    ``state`` from ``solve(..., sensitivities=True)``.  ``pressure_variance`` [Pa^2]: one
    value for every channel or one per channel (independent sensors).
    ``load_covariance`` (3, 3) [N^2]: of the tip force, when it is measured.  ``check``:
    verify first order by two warm solves per noise direction (module docstring).
    """
    from .sensitivity import Sensitivities
    if not isinstance(check, (bool, np.bool_)):
        raise InputError(f'check must be True or False, got {check!r}')
    if getattr(state, 'converged', None) is False:
        raise InputError(f'tip_covariance of a state without equilibrium ({state.message})')
    sens = getattr(state, 'sensitivities', None)
    if sens is None:
        raise InputError('tip_covariance needs solve(..., sensitivities=True)')
    if not isinstance(sens, Sensitivities):
        raise InputError(f'state.sensitivities must be Sensitivities, got '
                         f'{type(sens).__name__}')
    n = sens.tip.shape[1]
    var = _variances(pressure_variance, n)
    missing = [c for c, v, col in zip(getattr(sens.arm, 'channels', range(n)), var,
                                      sens.tip.T) if v > 0 and not np.all(np.isfinite(col))]
    if missing:
        raise InputError(f'no sensitivity for channels {missing} (the fixed bend plane '
                         f'cannot carry their perturbation): give them variance 0 or use '
                         f"bend_plane='free'")
    jp = np.concatenate([sens.plates, sens.tip_rotation[None]], axis=0)   # (n_pl + 1, 3, n)
    # Tip position and rotation jointly, for the 6 x 6 pose covariance.
    jt = np.vstack([sens.tip, sens.tip_rotation])                         # (6, n)
    var_pos = var > 0
    jp = np.where(var_pos[None, None, :], jp, 0.0)          # unused NaN columns drop out
    cov = np.einsum('kin,n,kjn->kij', jp, var, jp)
    jt = np.where(var_pos[None, :], jt, 0.0)
    pose = jt @ np.diag(var) @ jt.T
    if load_covariance is not None:
        try:
            lc = np.asarray(load_covariance, float)
        except (TypeError, ValueError):
            lc = np.full((0,), np.nan)
        if (lc.shape != (3, 3) or not np.all(np.isfinite(lc)) or not np.allclose(lc, lc.T)
                or np.linalg.eigvalsh(lc).min() < -1e-12 * max(1.0, np.abs(lc).max())):
            raise InputError(f'load_covariance must be a symmetric positive semi-definite '
                             f'finite 3 x 3 matrix [N^2], got {load_covariance!r}')
        if not (np.all(np.isfinite(sens.plates_force))
                and np.all(np.isfinite(sens.tip_rotation_force))):
            why = ("solve with sensitivities=True (these are 'pressures' only)"
                   if not sens.forces else "the fixed bend plane cannot carry those loads; "
                   "use bend_plane='free'")
            raise InputError(f'no tip-force sensitivity ({", ".join(sens.unavailable)}): '
                             f'{why}')
        jf = np.concatenate([sens.plates_force, sens.tip_rotation_force[None]], axis=0)
        cov = cov + np.einsum('kia,ab,kjb->kij', jf, lc, jf)
        jtf = np.vstack([sens.tip_force, sens.tip_rotation_force])
        pose = pose + jtf @ lc @ jtf.T
    ok, nonlin, note, probed = True, 0.0, '', np.zeros((0, n))
    if check and np.any(var > 0):
        ok, nonlin, note, probed = _first_order_check(state, sens, var)
    if sens.one_sided:
        note = (note + '; ' if note else '') + ('an actuator is at the law\'s zero-force '
                                                'kink: stiffness differs by load direction')
    return TipCovariance(tip=cov[-2], plates=cov[:-1], tip_rotation=cov[-1], tip_pose=pose,
                         first_order=ok, nonlinearity=nonlin, note=note, probed=probed)


def _first_order_check(state, sens, var):
    """Solve at +-2 sigma along every direction of the pressure noise (module docstring);
    returns (ok, nonlinearity, note, probed offsets [Pa])."""
    from .statics import solve
    sig = np.sqrt(var)
    w = sens.tip * sig[None, :]
    _u, s, vt = np.linalg.svd(w, full_matrices=True)
    spread = 2.0 * float(np.linalg.norm(s))
    dirs = [2.0 * v * sig for v in vt]
    dirs = [d for d in dirs if np.any(d != 0.0)]          # channels without noise drop out
    probed = np.array(dirs).reshape(len(dirs), len(sig))
    p0 = np.asarray(state.pressures, float)
    worst, where = 0.0, 0
    for k, dp in enumerate(probed):
        for sign in (1.0, -1.0):
            p = np.maximum(p0 + sign * dp, 0.0)
            # On the state's own branch: an unstable state (asked for) is followed as one.
            x = solve(sens.arm, p, sens.loads, start=state, steps=sens.steps, tol=sens.tol,
                      allow_unstable=state.stable is False)
            if not x.converged or x.snapped:
                return False, np.inf, (f'near a fold: no equilibrium on this branch 2 sigma '
                                       f'away along noise direction {k + 1} of '
                                       f'{len(probed)} '
                                       f'({x.message if not x.converged else "snapped"}); first '
                                       'order fails'), probed
            lin = sens.tip @ (p - p0)
            dep = float(np.linalg.norm(x.tip_position - state.tip_position - lin))
            d = dep / max(spread, 1e-15)
            if d > worst:
                worst, where = d, k
    if worst > NONLINEAR:
        return False, worst, (f'near a fold: along noise direction {where + 1} of '
                              f'{len(probed)} (singular value {_sv(s, where):.2e} m) the tip '
                              f'departs {100 * worst:.0f} % of the 2 sigma spread from the '
                              'linear response; first order fails'), probed
    return True, worst, '', probed


def _sv(s, k):
    return float(s[k]) if k < len(s) else 0.0
