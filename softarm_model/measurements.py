# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""What a lab measures on the arm, with its uncertainty: typed measurements for
:func:`~softarm_model.estimation.estimate`.

Every measurement holds a value in the base frame (or the plate's, for the gravity
direction), SI units, and its covariance.  Each predicts itself from a solved state and
linearizes that prediction from the state's plate sensitivities:

* :class:`TipPosition` and :class:`PlatePosition` (m, m^2): a marker or tracker on the tip
  or a plate's centre;
* :class:`PlatePose` (m and a unit quaternion; 6 x 6 covariance over position [m] and a
  small rotation vector [rad] in the base frame): a 6-DoF tracker;
* :class:`PlateGravity` (a unit vector in the plate's own axes; 3 x 3 covariance): the
  direction of gravity an IMU's accelerometer gives at rest.

The residual of a rotation is the rotation vector of ``R_measured R_model^T`` (base
frame); to first order it moves by minus the model's small rotation, which the
sensitivities give (``Sensitivities.plate_rotation``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from . import _check
from ._check import integer
from .errors import InputError

__all__ = ['Measurement', 'TipPosition', 'PlatePosition', 'PlatePose', 'PlateGravity']


def _numbers(value, what: str, unit: str) -> np.ndarray:
    """``value`` as a float array, real numbers only (no bools, no strings)."""
    raw = np.asarray(value, dtype=object) if not isinstance(value, np.ndarray) else value
    if isinstance(value, (str, bytes)) or raw.dtype.kind in 'bUSV' or (
            raw.dtype.kind == 'O' and not all(_check._is_real(x) for x in raw.ravel())):
        raise InputError(f'{what} must be real numbers [{unit}] (not bools or strings), got '
                         f'{value!r}')
    try:
        return np.array(raw, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f'{what} must be real numbers [{unit}], got {value!r}') from None


def _vector(value, n: int, what: str, unit: str) -> np.ndarray:
    a = _numbers(value, what, unit)
    if a.shape != (n,) or not np.isfinite(a).all():
        raise InputError(f'{what} must be {n} finite numbers [{unit}], got {value!r}')
    a.setflags(write=False)
    return a


def _covariance(value, n: int, what: str, unit: str) -> np.ndarray:
    """A symmetric positive-definite (n, n) covariance (a scalar or n variances are taken
    as a diagonal)."""
    c = _numbers(value, what, unit)
    if c.ndim == 0 or c.shape == (n,):
        c = np.diag(np.broadcast_to(c, (n,)).astype(float))
    if c.shape != (n, n) or not np.isfinite(c).all():
        raise InputError(f'{what} must be a finite ({n}, {n}) covariance [{unit}] (or {n} '
                         f'variances), got shape {c.shape}')
    if not np.allclose(c, c.T, rtol=1e-9, atol=0.0):
        raise InputError(f'{what} must be symmetric')
    ev = np.linalg.eigvalsh(0.5 * (c + c.T))
    if not ev[0] > 0.0:
        raise InputError(f'{what} must be positive definite (every variance > 0 [{unit}]); '
                         f'eigenvalues {ev}')
    var = np.diag(c)
    if not (var.min() >= MIN_VARIANCE and var.max() <= MAX_VARIANCE):
        raise InputError(f'{what}: variances {var.min():.3g} to {var.max():.3g} [{unit}]; '
                         f'allowed [{MIN_VARIANCE:g}, {MAX_VARIANCE:g}]')
    # Conditioning of the correlations (units apart: a force's N^2 beside a pressure's Pa^2
    # is no ill-conditioning; correlations near +-1 are).
    sd = np.sqrt(var)
    rho = np.linalg.eigvalsh(c / np.outer(sd, sd))
    if not rho[0] >= rho[-1] / MAX_COND:
        raise InputError(f'{what}: its correlations are singular to {rho[0] / rho[-1]:.1e} '
                         f'(allowed down to {1 / MAX_COND:g}; beyond, the whitened problem '
                         'loses every digit): some combination has (almost) no variance')
    c.setflags(write=False)
    return c


#: Covariances are refused beyond these eigenvalues (in their SI units squared) and this
#: condition number: whitening then loses the digits the fit needs (float64 keeps 16).
MIN_VARIANCE = 1e-30
MAX_VARIANCE = 1e30
MAX_COND = 1e12


def _plate(value, what: str) -> int:
    return integer(value, what, lo=-10 ** 6, hi=10 ** 6)


def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class Measurement:
    """Base of the measurement types: ``size`` components, ``covariance`` (size, size).

    ``residual(state, gravity)`` is measured minus predicted (rotations: the rotation vector
    of R_measured R_model^T); ``jacobian(state, dpos, drot, gravity, dgravity)`` is the
    prediction's derivative in the unknowns (``dpos``, ``drot``: the plates' position [m]
    and small-rotation [rad] derivatives, (n_plates, 3, n); ``gravity``: the unit gravity
    direction in the base frame, ``dgravity`` its derivative (3, n))."""

    size = 0
    covariance: np.ndarray | float   # (k, k); a scalar or k variances: a diagonal
    plate: int

    @property
    def kind(self) -> str:
        return type(self).__name__

    def check(self, n_plates: int) -> int:
        """The plate index in [0, n_plates) (negative ones count from the tip)."""
        if not -n_plates <= self.plate < n_plates:
            raise InputError(f'{self.kind}.plate={self.plate} out of range for an arm of '
                             f'{n_plates} plates (0 = base ... {n_plates - 1} = tip, or '
                             'negative from the tip)')
        return self.plate % n_plates

    def needs_gravity(self) -> bool:
        return False


@dataclass(frozen=True, eq=False)
class PlatePosition(Measurement):
    """Plate ``plate``'s centre measured at ``position`` [m] (base frame), covariance
    [m^2] (3 x 3, 3 variances or one)."""

    plate: int
    position: np.ndarray
    covariance: np.ndarray | float   # (k, k); a scalar or k variances: a diagonal
    size = 3

    def __post_init__(self):
        object.__setattr__(self, 'plate', _plate(self.plate, f'{self.kind}.plate'))
        object.__setattr__(self, 'position', _vector(self.position, 3,
                                                     f'{self.kind}.position', 'm'))
        object.__setattr__(self, 'covariance', _covariance(self.covariance, 3,
                                                           f'{self.kind}.covariance', 'm^2'))

    def residual(self, state, gravity=None) -> np.ndarray:
        return self.position - state.plate_positions[self.plate]

    def jacobian(self, state, dpos, drot, gravity=None, dgravity=None) -> np.ndarray:
        return dpos[self.plate]


@dataclass(frozen=True, eq=False)
class TipPosition(PlatePosition):
    """The tip (the last plate's centre) measured at ``position`` [m], covariance [m^2]."""

    plate: int = -1
    position: np.ndarray = None  # type: ignore[assignment]  # set by __init__
    covariance: np.ndarray = None  # type: ignore[assignment]

    def __init__(self, position, covariance):
        object.__setattr__(self, 'plate', -1)
        object.__setattr__(self, 'position', position)
        object.__setattr__(self, 'covariance', covariance)
        self.__post_init__()


#: A pose's quaternion is normalized where its norm is within this of 1 (four printed
#: decimals: 0.7071 twice is 1 - 1e-5).
QUAT_NORM_TOL = 1e-3


def _rotvec_right_jacobian_inverse(r: np.ndarray) -> np.ndarray:
    """J_r^-1(r): log(exp(r) exp(-w)) = r - J_r^-1(r) w + O(w^2) (rotation vectors)."""
    th = float(np.linalg.norm(r))
    k = _skew(r)
    if th < 1e-8:
        return np.eye(3) + 0.5 * k
    c = 1.0 / th ** 2 - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    return np.eye(3) + 0.5 * k + c * (k @ k)


@dataclass(frozen=True, eq=False)
class PlatePose(Measurement):
    """Plate ``plate``'s pose: ``pose`` = x, y, z [m], qx, qy, qz, qw (a unit quaternion,
    base frame; a 4 x 4 homogeneous transform is taken too); ``covariance`` (6 x 6) over
    position [m^2] then the small rotation vector in the base frame [rad^2]."""

    plate: int
    pose: np.ndarray
    covariance: np.ndarray | float   # (k, k); a scalar or k variances: a diagonal
    size = 6

    def __post_init__(self):
        object.__setattr__(self, 'plate', _plate(self.plate, 'PlatePose.plate'))
        p = np.array(_numbers(self.pose, 'PlatePose.pose', 'm, then a unit quaternion'))
        if p.shape == (4, 4) and np.isfinite(p).all():
            rot = p[:3, :3]
            if (not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6)
                    or np.linalg.det(rot) < 0 or not np.allclose(p[3], (0, 0, 0, 1))):
                raise InputError('PlatePose.pose: the 4 x 4 transform must hold a rotation '
                                 'and a last row (0, 0, 0, 1)')
            q = Rotation.from_matrix(rot).as_quat()
            p = np.concatenate([p[:3, 3], q])
        if p.shape != (7,) or not np.isfinite(p).all():
            raise InputError(f'PlatePose.pose must be 7 finite numbers (x y z [m], qx qy qz '
                             f'qw) or a 4 x 4 transform, got {self.pose!r}')
        n = float(np.linalg.norm(p[3:]))
        if not abs(n - 1.0) <= QUAT_NORM_TOL:
            raise InputError(f'PlatePose.pose: the quaternion must have unit norm (within '
                             f'{QUAT_NORM_TOL:g}; it is normalized), got {n:.9g}')
        p[3:] /= n
        p.setflags(write=False)
        object.__setattr__(self, 'pose', p)
        object.__setattr__(self, 'covariance', _covariance(
            self.covariance, 6, 'PlatePose.covariance', 'm^2 and rad^2'))

    def residual(self, state, gravity=None) -> np.ndarray:
        k = self.plate
        rot_model = state.rotations[state.plate_index[k]]
        rot_meas = Rotation.from_quat(self.pose[3:]).as_matrix()
        dr = Rotation.from_matrix(rot_meas @ rot_model.T).as_rotvec()
        return np.concatenate([self.pose[:3] - state.plate_positions[k], dr])

    def jacobian(self, state, dpos, drot, gravity=None, dgravity=None) -> np.ndarray:
        # r = log(R_meas R^T) with R -> exp(w) R: r - J_r^-1(r) w to first order
        r = self.residual(state)[3:]
        return np.vstack([dpos[self.plate], _rotvec_right_jacobian_inverse(r) @ drot[self.plate]])


@dataclass(frozen=True, eq=False)
class PlateGravity(Measurement):
    """The direction of gravity in plate ``plate``'s own axes (``direction``, normalized
    here; what an IMU's accelerometer gives at rest, sign flipped: it reads the support
    force, opposite to gravity), covariance (3 x 3, dimensionless: about rad^2 across the
    direction)."""

    plate: int
    direction: np.ndarray
    covariance: np.ndarray | float   # (k, k); a scalar or k variances: a diagonal
    size = 3

    def __post_init__(self):
        object.__setattr__(self, 'plate', _plate(self.plate, 'PlateGravity.plate'))
        d = np.array(_vector(self.direction, 3, 'PlateGravity.direction', 'unit vector'))
        big = float(np.abs(d).max())
        if big > 0.0:
            d /= big                               # no overflow or underflow in the norm
        n = float(np.linalg.norm(d))
        if not n > 0.0 or not math.isfinite(n):
            raise InputError('PlateGravity.direction must be a non-zero vector')
        d /= n
        d.setflags(write=False)
        object.__setattr__(self, 'direction', d)
        object.__setattr__(self, 'covariance', _covariance(
            self.covariance, 3, 'PlateGravity.covariance', '1 (rad^2 across the direction)'))

    def needs_gravity(self) -> bool:
        return True

    def residual(self, state, gravity=None) -> np.ndarray:
        rot = state.rotations[state.plate_index[self.plate]]
        return self.direction - rot.T @ gravity

    def jacobian(self, state, dpos, drot, gravity=None, dgravity=None) -> np.ndarray:
        # R' = (I + [w]x) R  =>  R'^T g = R^T g + R^T [g]x w  (and R^T dg from the mounting)
        rot = state.rotations[state.plate_index[self.plate]]
        h = rot.T @ _skew(gravity) @ drot[self.plate]
        return h if dgravity is None else h + rot.T @ dgravity


def whitener(cov: np.ndarray, what: str = 'covariance') -> np.ndarray:
    """L^-1 with cov = L L^T: whitened residuals ``L^-1 r`` have unit covariance."""
    try:
        w = np.linalg.inv(np.linalg.cholesky(cov))
    except np.linalg.LinAlgError:
        w = None
    if w is None or not np.isfinite(w).all():
        raise InputError(f'{what} cannot be whitened (not positive definite in float64)')
    return w


def check_all(measurements, n_plates: int, gravity: np.ndarray | None,
              allow_empty: bool = False) -> tuple:
    """The measurements as a tuple, each typed and its plate in range (InputError)."""
    if isinstance(measurements, Measurement):
        measurements = (measurements,)
    try:
        ms = tuple(measurements)
    except TypeError:
        raise InputError(f'measurements must be a sequence of TipPosition, PlatePosition, '
                         f'PlatePose or PlateGravity, got {measurements!r}') from None
    if not ms and not allow_empty:
        raise InputError('measurements: at least one is needed')
    fixed = []
    for i, m in enumerate(ms):
        if not isinstance(m, Measurement):
            raise InputError(f'measurements[{i}] must be a TipPosition, PlatePosition, '
                             f'PlatePose or PlateGravity, got {type(m).__name__}')
        m.check(n_plates)
        if m.needs_gravity() and gravity is None:
            raise InputError(f'measurements[{i}]: a PlateGravity needs loads with gravity '
                             '(the base mounting it is measured against)')
        fixed.append(m)
    return tuple(fixed)
