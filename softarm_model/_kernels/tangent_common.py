# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Pieces the three variational kernels share (``tangent_free``, ``tangent_planar``,
``tangent_fixed``): the stage tangent, the RK4 step on the tangent rows, the inverse 3 x 3
section Jacobian (Eqs. 13-15), the section equations' pressure terms, the in-plane section
tangent and the cable's tip-force tangent; and the tip-moment mismatch that the fixed-plane
kernel's residual (``integrate_plane._residual``) and its tangent both need."""
import math

from .jit import njit
from .law import law_eval_right


@njit(inline=True)
def stage_rows(T, rows, c, Kin):
    """``T.Yt`` <- ``T.Y + c Kin`` on the first ``rows`` tangent rows (a stage's tangent)."""
    for i in range(rows):
        for d in range(T.nd):
            T.Yt[i, d] = T.Y[i, d] + c * Kin[i, d]


@njit(inline=True)
def rk_step(T, hj, rows):
    """``T.Y += h/6 (K1 + 2 K2 + 2 K3 + K4)`` on the first ``rows`` tangent rows."""
    K = T.K
    s6 = hj / 6.0
    for i in range(rows):
        for d in range(T.nd):
            T.Y[i, d] += s6 * (K[0, i, d] + 2.0 * K[1, i, d] + 2.0 * K[2, i, d] + K[3, i, d])


@njit(inline=True)
def section_inverse3(law_id, lc, a0, a1, ax, ay, p, w, lam, kx, ky, dfp):
    """The inverse of the 3 x 3 section Jacobian in (lam, kx, ky) at a solution (Eqs.
    13-15: rows sum F, sum F ax, sum F ay), by cofactors; ``dfp`` <- w dF/dP per group
    (right-hand at 0 Pa).  Returns (ok, q00, q01, q02, q10, q11, q12, q20, q21, q22)."""
    j00 = 0.0
    j01 = 0.0
    j02 = 0.0
    j11 = 0.0
    j12 = 0.0
    j22 = 0.0
    for i in range(a0, a1):
        e = lam - 1.0 - ax[i] * kx - ay[i] * ky
        _f, dfe, dfdp = law_eval_right(law_id, lc, e, p[i])
        wd = w[i] * dfe
        j00 += wd
        j01 -= wd * ax[i]
        j02 -= wd * ay[i]
        j11 -= wd * ax[i] * ax[i]
        j12 -= wd * ax[i] * ay[i]
        j22 -= wd * ay[i] * ay[i]
        dfp[i] = w[i] * dfdp
    # J = [[j00, j01, j02], [-j01, j11, j12], [-j02, j12, j22]].
    a, b, cc = j00, j01, j02
    dd, ee, ff = -j01, j11, j12
    gg, hh, ii = -j02, j12, j22
    c00, c01, c02 = ee * ii - ff * hh, -(dd * ii - ff * gg), dd * hh - ee * gg
    det = a * c00 + b * c01 + cc * c02
    if det == 0.0 or not math.isfinite(det):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return (True, c00 / det, -(b * ii - cc * hh) / det, (b * ff - cc * ee) / det,
            c01 / det, (a * ii - cc * gg) / det, -(a * ff - cc * dd) / det,
            c02 / det, -(a * hh - b * gg) / det, (a * ee - b * dd) / det)


@njit(inline=True)
def pressure_terms3(dfp, dP, d, a0, a1, ax, ay, b0, b1, b2):
    """``(b0, b1, b2)`` less the pressure terms of direction ``d`` in the tangent of the
    section equations (Eqs. 13-15: rows sum F, sum F ax, sum F ay): ``dfp`` holds w dF/dP
    per actuator group, ``dP`` the groups' pressure tangents."""
    for i in range(a0, a1):
        q = dfp[i] * dP[i, d]
        if q != 0.0:
            b0 -= q
            b1 -= q * ax[i]
            b2 -= q * ay[i]
    return b0, b1, b2


@njit(inline=True)
def inplane_section_tangent(dfp, dP, d, a0, a1, an, moves_p, j00, j01, j11, det, b0, b1):
    """``(d lam, d kappa)`` of an in-plane section (Eqs. 13, 14) from the right-hand side
    ``(b0, b1)``, less the pressure terms where a direction moves a pressure (``an``: the
    offsets in the bend plane), with J = [[j00, j01], [-j01, j11]]: J^-1 = [[j11, -j01],
    [j01, j00]] / det."""
    if moves_p:
        for i in range(a0, a1):
            q = dfp[i] * dP[i, d]
            if q != 0.0:
                b0 -= q
                b1 -= q * an[i]
    return (j11 * b0 - j01 * b1) / det, (j01 * b0 + j00 * b1) / det


@njit(inline=True)
def tip_moment_mismatch(m0, m1, m2, alpha, qm, qm_loc, rt):
    """``M(L) - alpha (qm + R_t qm_loc)`` [N m], base frame: the distal moment at the tip
    less the applied tip moment (fixed ``qm``, follower ``qm_loc`` in the tip frame
    ``rt``)."""
    return (m0 - alpha * (qm[0] + rt[0, 0] * qm_loc[0] + rt[0, 1] * qm_loc[1]
                          + rt[0, 2] * qm_loc[2]),
            m1 - alpha * (qm[1] + rt[1, 0] * qm_loc[0] + rt[1, 1] * qm_loc[1]
                          + rt[1, 2] * qm_loc[2]),
            m2 - alpha * (qm[2] + rt[2, 0] * qm_loc[0] + rt[2, 1] * qm_loc[1]
                          + rt[2, 2] * qm_loc[2]))


@njit
def cable_tangent(alpha, cab_t, cab_a, p0, p1, p2, dp0, dp1, dp2):
    """Change of the cables' pull ``sum alpha t unit(a - p)`` [N] when the tip point ``p``
    moves by ``dp``: d unit(a - p) = -(I - u u^T) dp / |a - p|."""
    d0 = 0.0
    d1 = 0.0
    d2 = 0.0
    for c in range(len(cab_t)):
        vx, vy, vz = cab_a[c, 0] - p0, cab_a[c, 1] - p1, cab_a[c, 2] - p2
        ln = math.sqrt(vx * vx + vy * vy + vz * vz)
        if ln == 0.0 or not math.isfinite(ln):
            continue
        ux, uy, uz = vx / ln, vy / ln, vz / ln
        up = ux * dp0 + uy * dp1 + uz * dp2
        k = -alpha * cab_t[c] / ln
        d0 += k * (dp0 - ux * up)
        d1 += k * (dp1 - uy * up)
        d2 += k * (dp2 - uz * up)
    return d0, d1, d2
