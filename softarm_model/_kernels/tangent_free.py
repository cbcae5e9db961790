# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Variational equations of the free-plane kernel: forward sensitivities alongside the shape.

For every direction ``d`` of a :class:`~.layout.Tangent` the state tangent ``Y = dy/dd``
obeys the linearization of ``integrate_free._free_rhs``.  The section solution (lam, kx, ky) is an
implicit function of the section loads and the pressures (Eqs. 13-15): with the section
Jacobian ``J`` (the one the section Newton solve converged with),

    J dv = (dN, -dM.e_y, dM.e_x) - dR/dp dp,    dR/dp_i = w_i dF_i/dP (1, ax_i, ay_i),

and then ``p' = lam e_z`` etc. are differentiated by the product rule.  Each RK4 stage's
tangent is taken at that stage's state and section solution, so the result is the exact
derivative of the discrete RK4 map, except for the re-projection of the frame onto SO(3)
(it moves the frame by O(h^5) and its derivative is taken as the identity; measured effect
on the Jacobians below 1e-9 relative).  At a channel at exactly 0 Pa the pressure
derivative is the right-hand one (:func:`~.law.law_eval_right`).
"""

from .jit import njit
from .layout import NY
from .tangent_common import cable_tangent, pressure_terms3, section_inverse3, stage_rows


@njit(inline=True)
def tangent_rhs(law_id, lc, a0, a1, ax, ay, p, w, yt, f, g, T, c, Kin, Kout):
    """``Kout`` <- d(rhs)/d(direction) at the stage state ``yt`` (section solution ``g``),
    for the stage tangent ``T.Y + c Kin``.  Returns False for a singular section."""
    nd = T.nd
    Yt, dF, dP, dfp = T.Yt, T.dF, T.dP, T.dfp
    stage_rows(T, NY, c, Kin)
    lam, kx, ky = g[0], g[1], g[2]
    ok, q00, q01, q02, q10, q11, q12, q20, q21, q22 = section_inverse3(
        law_id, lc, a0, a1, ax, ay, p, w, lam, kx, ky, dfp)
    if not ok:
        return False
    f0, f1, f2 = f[0], f[1], f[2]
    cx = yt[10] * f2 - yt[11] * f1
    cy = yt[11] * f0 - yt[9] * f2
    cz = yt[9] * f1 - yt[10] * f0
    for d in range(nd):
        dn = (f0 * Yt[9, d] + f1 * Yt[10, d] + f2 * Yt[11, d]
              + dF[0, d] * yt[9] + dF[1, d] * yt[10] + dF[2, d] * yt[11])
        dmx = 0.0
        dmy = 0.0
        for i in range(3):
            dmx += Yt[12 + i, d] * yt[3 + i] + yt[12 + i] * Yt[3 + i, d]
            dmy += Yt[12 + i, d] * yt[6 + i] + yt[12 + i] * Yt[6 + i, d]
        b0, b1, b2 = pressure_terms3(dfp, dP, d, a0, a1, ax, ay, dn, -dmy, dmx)
        dl = q00 * b0 + q01 * b1 + q02 * b2
        dkx = q10 * b0 + q11 * b1 + q12 * b2
        dky = q20 * b0 + q21 * b1 + q22 * b2
        for i in range(3):
            ez, dez = yt[9 + i], Yt[9 + i, d]
            Kout[i, d] = dl * ez + lam * dez
            Kout[3 + i, d] = -(dkx * ez + kx * dez)
            Kout[6 + i, d] = -(dky * ez + ky * dez)
            Kout[9 + i, d] = (dkx * yt[3 + i] + kx * Yt[3 + i, d]
                              + dky * yt[6 + i] + ky * Yt[6 + i, d])
        dcx = (Yt[10, d] * f2 + yt[10] * dF[2, d]) - (Yt[11, d] * f1 + yt[11] * dF[1, d])
        dcy = (Yt[11, d] * f0 + yt[11] * dF[0, d]) - (Yt[9, d] * f2 + yt[9] * dF[2, d])
        dcz = (Yt[9, d] * f1 + yt[9] * dF[1, d]) - (Yt[10, d] * f0 + yt[10] * dF[0, d])
        Kout[12, d] = -(dl * cx + lam * dcx)
        Kout[13, d] = -(dl * cy + lam * dcy)
        Kout[14, d] = -(dl * cz + lam * dcz)
    return True


@njit
def tangent_start(T):
    """Base state tangents ``T.Y0``: the base-moment unknowns are the first three
    directions (``layout.tangent``); a base-frame rotation omega starts at de_i =
    omega x e_i."""
    for i in range(NY):
        for d in range(T.nd):
            T.Y[i, d] = T.Y0[i, d]


@njit(inline=True)
def tangent_record(T, j):
    """Store the state tangents at node ``j`` (skipped when ``T.node`` has no rows: the
    shooting Jacobian alone is wanted)."""
    if T.node.shape[0] == 0:
        return
    for i in range(NY):
        for d in range(T.nd):
            T.node[j, i, d] = T.Y[i, d]


@njit
def tangent_residual(n_f, y, alpha, qm_loc, f_loc, cab_t, cab_a, T):
    """Tangent of ``integrate_free._residual_free`` in every direction (into ``T.dres``)."""
    Y = T.Y
    for d in range(T.nd):
        for i in range(3):
            T.dres[i, d] = Y[12 + i, d] - alpha * (Y[3 + i, d] * qm_loc[0]
                                                   + Y[6 + i, d] * qm_loc[1]
                                                   + Y[9 + i, d] * qm_loc[2])
        if n_f == 0:
            continue
        dft0 = 0.0
        dft1 = 0.0
        dft2 = 0.0
        for i in range(3):
            v = alpha * (Y[3 + i, d] * f_loc[0] + Y[6 + i, d] * f_loc[1]
                         + Y[9 + i, d] * f_loc[2])
            if i == 0:
                dft0 += v
            elif i == 1:
                dft1 += v
            else:
                dft2 += v
        c0, c1, c2 = cable_tangent(alpha, cab_t, cab_a, y[0], y[1], y[2], Y[0, d], Y[1, d],
                                   Y[2, d])
        dft0 += c0
        dft1 += c1
        dft2 += c2
        T.dres[3, d] = T.dFV[0, d] - dft0
        T.dres[4, d] = T.dFV[1, d] - dft1
        T.dres[5, d] = T.dFV[2, d] - dft2
