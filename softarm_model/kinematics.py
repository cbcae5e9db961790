# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Kinematics of the base curve and the neutral axis (Eqs. 1-8, Appendix B), as array functions."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ['rotation_to_quaternion', 'arc_points', 'actuator_strains', 'base_curvature',
           'stretch_from_neutral_axis', 'base_curvature_from_neutral_axis',
           'neutral_axis_from_base_curve', 'bend_direction']


def rotation_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """Convert rotation matrices (..., 3, 3) to unit quaternions (..., 4) as x, y, z, w."""
    r = np.asarray(rot, float)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    q = np.empty(r.shape[:-2] + (4,))
    q[..., 3] = 0.5 * np.sqrt(np.maximum(0.0, 1.0 + m00 + m11 + m22))
    q[..., 0] = 0.5 * np.sqrt(np.maximum(0.0, 1.0 + m00 - m11 - m22))
    q[..., 1] = 0.5 * np.sqrt(np.maximum(0.0, 1.0 - m00 + m11 - m22))
    q[..., 2] = 0.5 * np.sqrt(np.maximum(0.0, 1.0 - m00 - m11 + m22))
    q[..., 0] = np.copysign(q[..., 0], r[..., 2, 1] - r[..., 1, 2])
    q[..., 1] = np.copysign(q[..., 1], r[..., 0, 2] - r[..., 2, 0])
    q[..., 2] = np.copysign(q[..., 2], r[..., 1, 0] - r[..., 0, 1])
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def arc_points(s: ArrayLike, stretch: float, s_curvature: float) -> np.ndarray:
    """In-plane base curve (x', z') [m] of a constant-curvature segment at arc lengths ``s``.

    Closed-form integral of Eq. 2 for constant stretch and s-curvature (kappa_s, 1/m).
    """
    s = np.asarray(s, float)
    half = 0.5 * s_curvature * s
    sinc = np.sinc(half / np.pi)
    return np.stack([stretch * s * sinc * np.sin(half), stretch * s * sinc * np.cos(half)], -1)


def actuator_strains(stretch: ArrayLike, s_curvature: ArrayLike,
                     normal_offsets: ArrayLike) -> np.ndarray:
    """Actuator strains ``lambda_c - a'_n kappa_s - 1`` (Eqs. 7-8)."""
    return np.asarray(stretch) - np.asarray(normal_offsets) * np.asarray(s_curvature) - 1.0


def base_curvature(stretch: ArrayLike, s_curvature: ArrayLike) -> np.ndarray:
    """Curvature in the world, kappa_c = kappa_s / lambda_c (Eq. 1)."""
    return np.asarray(s_curvature) / np.asarray(stretch)


def stretch_from_neutral_axis(height: ArrayLike, kappa_na: ArrayLike) -> np.ndarray:
    """Base-curve stretch lambda_c = 1 + h kappa_NA (Eq. B.1)."""
    return 1.0 + np.asarray(height) * np.asarray(kappa_na)


def base_curvature_from_neutral_axis(height: ArrayLike,
                                     kappa_na: ArrayLike) -> np.ndarray:
    """Base curvature from 1/kappa_c = 1/kappa_NA + h (Eq. B.2), written without division."""
    k = np.asarray(kappa_na, float)
    return k / (1.0 + np.asarray(height) * k)


def neutral_axis_from_base_curve(stretch: ArrayLike,
                                 s_curvature: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Neutral-axis height h [m] and curvature kappa_NA [1/m] from stretch and s-curvature.

    Inverse of Eqs. B.1-B.2: the unit-stretch line lies at offset h = (lambda_c - 1) /
    kappa_s and rotates at kappa_NA = kappa_s.  h is infinite for a straight section.
    """
    lam, ks = np.asarray(stretch, float), np.asarray(s_curvature, float)
    with np.errstate(divide='ignore', invalid='ignore'):
        h = np.where(ks != 0.0, (lam - 1.0) / ks, np.copysign(np.inf, lam - 1.0))
    return h, ks


def bend_direction(theta_b: ArrayLike, s_curvature: ArrayLike) -> np.ndarray:
    """Bend direction [rad] in (-pi, pi]: theta_b, turned by pi where the curvature is < 0."""
    tb = np.asarray(theta_b, float) + np.where(np.asarray(s_curvature) < 0.0, np.pi, 0.0)
    return np.angle(np.exp(1j * tb))
