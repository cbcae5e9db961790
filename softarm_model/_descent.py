# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Energy descent on the shooting family: where the arm goes when its branch ends.

A shooting run from the base with unknowns ``u`` (base moment, and the tip force of
cables) gives a shape that is in equilibrium everywhere except at the tip, where the
moment (and the cable force) does not match: the residual ``r(u)``.  The total potential
energy of that shape, ``Phi(u)``, has the gradient

    dPhi/du = A(u)^T r(u),     A = d(tip rotation, tip position)/du

(the first variation of a shape that satisfies the interior equilibrium equations is its
tip boundary term), which the variational equations give with the residual.  Its
stationary points with ``r = 0`` are the equilibria; descending ``Phi`` from a state that
lost its stability, along the critical mode, follows the energy downhill as the arm does
when it snaps, and ends at an equilibrium that is a minimum along the family.  Quasi-
Newton (BFGS) steps in the scaled unknowns, with a line search on the directional
derivative alone (no energy values: each probe is one integration with its tangents);
exact Newton finishes once the residual is small.  The caller checks the stability index
of what it returns (a minimum along the family can still be unstable in directions the
family does not span).
"""
from __future__ import annotations

import math
import threading
from typing import NamedTuple

import numpy as np

from ._kernels import layout as kl
from ._kernels.layout import tangent, tip_force_components
from ._paths import _evaluate, _scales, _shoot, _view

MAX_EVALUATIONS = 400       # integrations one descent may spend
MAX_LINE = 16               # probes per line search
#: Scaled residual [N] below which exact Newton finishes the descent.
HANDOVER = 1e-3
_CURVATURE = 0.5            # a probe is accepted where |dPhi/dt| fell to this fraction


class Descent(NamedTuple):
    """Outcome of :func:`descend`: ``status`` (``_kernels.layout.SH_*`` or a reason), the
    unknowns, the scaled Jacobian there, the residual norm, integrations spent."""

    status: object
    u: np.ndarray
    jac: np.ndarray
    norm: float
    evaluations: int


def _tangent_for(ca, n_m: int, n_f: int):
    key = ('_descent_tangent', n_m, n_f, threading.get_ident())
    tg = ca.__dict__.get(key)
    if tg is None:
        n_u = n_m + n_f
        tg = ca.__dict__[key] = tangent(n_u, n_u, ca.n_nodes, len(ca.group_channel), n_u,
                                        n_m, n_f)
    return tg


def _rotation_tangent(rot: np.ndarray, d_frame: np.ndarray) -> np.ndarray:
    """Small rotation (3, k) of a frame whose columns move by ``d_frame`` (9, k)."""
    e = rot.T
    d = d_frame.reshape(3, 3, -1)
    return 0.5 * np.stack([e[:, 1] @ d[:, 2] - e[:, 2] @ d[:, 1],
                           e[:, 2] @ d[:, 0] - e[:, 0] @ d[:, 2],
                           e[:, 0] @ d[:, 1] - e[:, 1] @ d[:, 0]])


def gradient(ca, cl, p, out, u, alpha, n_m):
    """(scaled gradient of Phi, scaled residual, scaled Jacobian, residual norm) at ``u``,
    or None where the shape does not exist (no section equilibrium)."""
    n_u = len(u)
    tg = _tangent_for(ca, n_m, cl.n_f)
    ok, r_s, jac, norm, _node = _evaluate(ca, cl, p, out, u, alpha, n_m, tg)
    if not ok or not np.isfinite(r_s).all():
        return None
    uscale, rscale = _scales(ca, cl, n_m, n_u)
    tip = tg.node[-1][:, :n_u]
    om = _rotation_tangent(_view(ca, out, 'rotations')[-1], tip[3:12])
    rows = [om[[1]] if n_m == 1 else om]
    if cl.n_f:
        rows.append(tip[list(tip_force_components(cl.n_f))])
    a = np.vstack(rows)
    g = a.T @ (r_s / rscale)
    return g * uscale, r_s, jac, norm, a


def _convex(a, jac, ca, cl, n_m) -> bool:
    """Whether the family's energy Hessian A^T dr/du is positive definite here (the
    descent is in a minimum's basin, where Newton may finish it)."""
    n = jac.shape[0]
    uscale, rscale = _scales(ca, cl, n_m, n)
    h = a.T @ (jac / (rscale[:, None] * uscale[None, :]))
    h = uscale[:, None] * h * uscale[None, :]
    ev = np.linalg.eigvalsh(0.5 * (h + h.T))
    return bool(ev[0] > 1e-9 * max(1e-300, float(np.abs(ev).max())))


def descend(ca, cl, p, out, u0, alpha, n_m, direction, tol, max_iter=40) -> Descent:
    """Descend ``Phi`` from ``u0`` at load fraction ``alpha``, first along ``direction``
    (scaled unknowns; its sign is chosen downhill, + where the slope is symmetric)."""
    n = len(u0)
    uscale, _rscale = _scales(ca, cl, n_m, n)
    x = u0 / uscale
    got = gradient(ca, cl, p, out, x * uscale, alpha, n_m)
    nfev = 1
    if got is None:
        return Descent(kl.SH_LOCAL_FAIL, u0, np.zeros((n, n)), math.inf, nfev)
    g, r_s, jac, norm, amat = got
    v = np.asarray(direction, float)
    v = v / max(float(np.linalg.norm(v)), 1e-300)
    slope = float(g @ v)
    d = -v if slope > 1e-3 * float(np.linalg.norm(g)) else v
    hinv = None
    step0 = 0.1
    for k in range(MAX_EVALUATIONS):
        # The first step leaves the start along the mode even where the start is an
        # equilibrium (an unstable one: its slope along the mode is zero).
        if k and np.abs(r_s).max() <= HANDOVER and _convex(amat, jac, ca, cl, n_m):
            break
        if nfev > MAX_EVALUATIONS:
            return Descent(kl.SH_MAX_ITER, x * uscale, jac, norm, nfev)
        slope = float(g @ d)
        if k and not slope < 0.0:
            d = -g if hinv is None else -(hinv @ g)
            slope = float(g @ d)
            if not slope < 0.0:
                d, slope = -g, -float(g @ g)
            if slope == 0.0:
                return Descent('a stationary point of the energy that is no equilibrium',
                               x * uscale, jac, norm, nfev)
        found = _line(ca, cl, p, out, x, d, slope, step0, alpha, n_m, uscale)
        nfev += found[-1]
        if found[0] is None:
            return Descent('the descent left the shapes the arm can take', x * uscale, jac,
                           norm, nfev)
        tau, g_new, r_new, jac_new, norm_new, amat, _k = found
        s = tau * d
        y = g_new - g
        sy = float(s @ y)
        if sy > 1e-12 * float(np.linalg.norm(s)) * float(np.linalg.norm(y)):
            if hinv is None:
                hinv = (sy / float(y @ y)) * np.eye(n)
            rho = 1.0 / sy
            v1 = np.eye(n) - rho * np.outer(s, y)
            hinv = v1 @ hinv @ v1.T + rho * np.outer(s, s)
        x, g, r_s, jac, norm = x + s, g_new, r_new, jac_new, norm_new
        d = -(hinv @ g) if hinv is not None else -g
        step0 = 1.0
    u = x * uscale
    jac = jac.copy()
    status, it, fe, norm, _node = _shoot(ca, cl, p, out, u, jac, True, alpha, n_m, tol,
                                         max_iter)
    return Descent(status, u, jac, norm, nfev + fe)


def _line(ca, cl, p, out, x, d, slope0, tau, alpha, n_m, uscale):
    """Line search on the directional derivative: (tau, gradient, residual, Jacobian,
    norm, tip tangent A, probes) with |dPhi/dtau| below ``_CURVATURE`` x the steepest
    slope met, or Nones."""
    lo, dlo, hi, dhi = 0.0, min(slope0, 0.0), None, None
    ref = min(slope0, 0.0)      # the steepest slope met so far (a saddle starts flat)
    best = None
    for k in range(1, MAX_LINE + 1):
        got = gradient(ca, cl, p, out, (x + tau * d) * uscale, alpha, n_m)
        if got is None:                       # no shape there: too far
            hi, dhi = tau, None
            tau = 0.5 * (lo + tau)
            continue
        g, r_s, jac, norm, amat = got
        dphi = float(g @ d)
        best = (tau, g, r_s, jac, norm, amat, k)
        if ref < 0.0 and abs(dphi) <= _CURVATURE * abs(ref):
            return best
        if dphi < 0.0:
            ref = min(ref, dphi)
            lo, dlo = tau, dphi
            if hi is None:
                tau *= 2.0
                continue
        else:
            hi, dhi = tau, dphi
        if dhi is not None:                   # secant inside the bracket, safeguarded
            t = lo - dlo * (hi - lo) / (dhi - dlo)
            tau = min(max(t, lo + 0.1 * (hi - lo)), hi - 0.1 * (hi - lo))
        else:
            tau = 0.5 * (lo + hi)
    if best is None or best[0] <= 0.0:
        return (None,) * 6 + (MAX_LINE,)
    return best[:6] + (MAX_LINE,)
