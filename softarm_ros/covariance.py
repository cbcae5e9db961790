# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The tip pose covariance the node publishes, fit to be fused (robot_localization and
the like): first order in the pressure noise (:func:`softarm_model.tip_covariance`), plus
the tip-force noise where ``wrench_force_sigma`` is set, plus a model-error floor.

The floor is what the model gets wrong however well the pressures are known: an
isotropic ``model_position_sigma`` [m] per axis and ``model_rotation_sigma`` [rad] per axis.
Negative (the default): the arm file's ``calibration: model_error: position_sigma_m``
(``softarm-calibrate`` fits it on the held-out samples) where it has one, else
:data:`DEFAULT_POSITION_SIGMA_M`; the rotation, which a calibration does not measure,
:data:`DEFAULT_ROTATION_SIGMA_RAD`.  With the floor the covariance has full rank, also on
a planar arm solved in its plane (whose first-order terms out of the plane are zero).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import softarm_model as sm

__all__ = ['DEFAULT_POSITION_SIGMA_M', 'DEFAULT_ROTATION_SIGMA_RAD', 'ModelError',
           'model_error', 'tip_pose_covariance']

#: Position floor [m] without a calibration residual: the order of the paper's smallest
#: tip errors (Tables 1-3: 3 to 60 mm).
DEFAULT_POSITION_SIGMA_M = 5e-3
#: Rotation floor [rad] (about 3 degrees).
DEFAULT_ROTATION_SIGMA_RAD = 0.05


@dataclass(frozen=True)
class ModelError:
    """The model-error floor: sigmas per axis and where each came from."""

    position_sigma_m: float
    rotation_sigma_rad: float
    source: str

    @property
    def covariance(self) -> np.ndarray:
        """(6, 6): position [m^2], then rotation [rad^2]."""
        return np.diag([self.position_sigma_m ** 2] * 3 + [self.rotation_sigma_rad ** 2] * 3)


def model_error(arm: sm.Arm, position_sigma_m: float = -1.0,
                rotation_sigma_rad: float = -1.0, guess: bool = True) -> ModelError:
    """The floor for ``arm`` from the parameters (negative: automatic, module docstring).
    ``guess=False``: no default where neither a parameter nor the calibration gives one
    (0: the replay's ellipsoid test asks whether the noise explains the errors, and a
    guessed floor would answer for it)."""
    cal = getattr(arm, 'calibration', None)
    residual = getattr(cal, 'model_position_sigma_m', None)
    if position_sigma_m >= 0:
        pos, src = float(position_sigma_m), 'model_position_sigma'
    elif residual is not None:
        pos, src = float(residual), "the arm file's calibration (model_error)"
    elif guess:
        pos, src = DEFAULT_POSITION_SIGMA_M, 'the default (no calibration model_error)'
    else:
        pos, src = 0.0, 'none (no calibration model_error)'
    rot = (float(rotation_sigma_rad) if rotation_sigma_rad >= 0
           else DEFAULT_ROTATION_SIGMA_RAD if guess else 0.0)
    return ModelError(pos, rot, src)


def tip_pose_covariance(state: sm.ArmState, pressure_variance, floor: ModelError,
                        force_sigma_n: float = 0.0) -> np.ndarray | None:
    """(6, 6) tip pose covariance (position [m^2], rotation vector [rad^2], base frame) of
    a state solved with sensitivities (the tip-force columns where ``force_sigma_n`` > 0),
    or None where it is not finite."""
    load_cov = (force_sigma_n ** 2 * np.eye(3)
                if force_sigma_n > 0 and state.sensitivities is not None
                and state.sensitivities.forces else None)
    try:
        cov = sm.tip_covariance(state, pressure_variance, load_cov, check=False).tip_pose
    except sm.InputError:           # e.g. tip-force columns the fixed bend plane lacks
        return None
    cov = cov + floor.covariance
    return cov if np.all(np.isfinite(cov)) else None


#: Bisection steps of :func:`fit_position_floor` (each halves the bracket [0, 1 m]: the
#: floor is then known to 1 m / 2^40, far below a motion-capture's resolution).
FLOOR_BISECTIONS = 40


def fit_position_floor(errors, covariances, measurement_cov, coverage: float = 0.95,
                       chi2: float = 7.814727903251178) -> float:
    """The smallest model-error floor ``s`` [m per axis] with which at least ``coverage``
    of the tip ``errors`` (n, 3) [m] lie inside their 95 % ellipsoids, ``e^T (C + M +
    s^2 I)^-1 e <= chi2`` (``covariances`` (n, 3, 3): the predicted pressure-noise ones;
    ``measurement_cov`` (3, 3): the motion capture's).  0 where the pressure noise covers
    them already; 1 m at most (a bounded bisection, :data:`FLOOR_BISECTIONS`)."""
    e = np.asarray(errors, float)
    c = np.asarray(covariances, float)
    ok = np.isfinite(e).all(axis=1) & np.isfinite(c).all(axis=(1, 2))
    e, c = e[ok], c[ok] + np.asarray(measurement_cov, float)
    if not len(e):
        return 0.0

    def covered(s: float) -> float:
        # e^T m^+ e over the support of m; an error with a part outside it is outside
        # every ellipsoid (a planar arm without motion-capture noise: nothing off-plane).
        m = c + s * s * np.eye(3)
        mp = np.linalg.pinv(m, rcond=1e-12, hermitian=True)
        w = np.einsum('nij,nj->ni', mp, e)
        d2 = np.einsum('ni,ni->n', e, w)
        off = np.linalg.norm(e - np.einsum('nij,nj->ni', m, w), axis=1) > 1e-9 * (
            np.linalg.norm(e, axis=1) + 1e-300)
        return float(np.mean((d2 <= chi2) & ~off))
    if covered(0.0) >= coverage:
        return 0.0
    lo, hi = 0.0, 1.0
    for _ in range(FLOOR_BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if covered(mid) >= coverage else (mid, hi)
    return hi
