# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The paper's error metrics (Section 4, Tables 1-4) as array functions."""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ['to_base_frame', 'distance_errors', 'bend_plane_fit', 'regression_r2',
           'angle_error_deg']


def to_base_frame(plates_world: np.ndarray) -> np.ndarray:
    """Measured plate positions (n_plates, 3) [m] in the frame of the measured base plate."""
    base = plates_world[0]
    rot = Rotation.from_quat(base[3:])
    return rot.inv().apply(plates_world[:, :3] - base[:3])


def distance_errors(model: np.ndarray, measured: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(whole-length average [m], tip [m], per-plate [m]) distance errors.

    The average runs over the plates after the base: the paper's "six points evenly spaced
    along the segment" for a seven-plate segment (Table 1); the tip error is Table 2's.
    """
    d = np.linalg.norm(model - measured, axis=1)
    return float(d[1:].mean()), float(d[-1]), d


def bend_plane_fit(points_xy: np.ndarray) -> tuple[float, float, float]:
    """Line fit to plate positions in the base x-y plane (Section 4.4, Table 4).

    Orthogonal least squares through the points; returns (bend direction [rad] of the line
    oriented toward the tip, R^2 = 1 - SS_perp / SS_total, RMSE of the perpendicular
    residuals [m]).
    """
    p = np.asarray(points_xy, float)
    c = p.mean(axis=0)
    q = p - c
    _u, s, vt = np.linalg.svd(q, full_matrices=False)
    d = vt[0]
    if d @ (p[-1] - p[0]) < 0:
        d = -d
    perp = q @ np.array([-d[1], d[0]])
    ss_tot = float((q ** 2).sum())
    r2 = 1.0 - float((perp ** 2).sum()) / ss_tot if ss_tot > 0 else float('nan')
    return float(np.arctan2(d[1], d[0])), r2, float(np.sqrt(np.mean(perp ** 2)))


def regression_r2(points_xy: np.ndarray) -> float:
    """The usual regression R^2 of y on x (ordinary least squares), 1 - SS_res / SS_y.

    Beside :func:`bend_plane_fit`'s orthogonal R^2 (the paper does not say which it used):
    the two agree for a bend plane near the x axis, and the regression R^2 falls toward 0
    as the plane turns toward the y axis, where y barely depends on x.
    """
    p = np.asarray(points_xy, float)
    x, y = p[:, 0] - p[:, 0].mean(), p[:, 1] - p[:, 1].mean()
    sxx, syy = float(x @ x), float(y @ y)
    if sxx == 0 or syy == 0:
        return float('nan')
    return float((x @ y) ** 2 / (sxx * syy))


def angle_error_deg(a_rad, b_rad) -> np.ndarray:
    """Wrapped difference a - b in degrees, in (-180, 180]."""
    return np.degrees(np.angle(np.exp(1j * (np.asarray(a_rad) - np.asarray(b_rad)))))
