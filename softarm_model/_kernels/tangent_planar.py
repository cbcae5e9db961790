# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Variational equations of the planar kernel (``integrate_plane.integrate`` on a planar arm).

The planar state, in the base frame, is the tangent angle ``theta`` (from the base axis
towards +x), the base-curve point ``(x, z)`` and the moment component ``M_y``:

    theta' = kappa_s,   x' = lam sin(theta),   z' = lam cos(theta),
    M_y' = -lam (e_t x F_d)_y = -lam (cos(theta) F_x - sin(theta) F_z)      (Eqs. 2-4, 12)

with ``(lam, kappa_s)`` the in-plane section solution (Eqs. 13, 14):
``sum F_i = F_d . e_t`` and ``sum F_i a_i = M_y``'s reaction.  For every direction of a
:class:`~.layout.Tangent` the tangent rows 0-3 of ``T.Y`` hold ``d(theta, x, z, M_y)``; the
section tangent comes from the 2 x 2 section Jacobian ``J dv = (dN, -dM_y) - dR/dP dP``,
and each RK4 stage is differentiated at its own state, so the result is the exact
derivative of the discrete map.  Node tangents are written in the free kernel's layout
(p, e_x, e_y, e_z, M; :data:`~.layout.NY` rows) so that one consumer reads both kernels.

Out of the plane (the directions from ``T.n_in`` on; an arm mirror-symmetric about its
plane, whose in-plane states the free kernel's linearization splits into an in-plane and
an out-of-plane part): rows 4-8 hold ``(a, b, dp_y, dM_x, dM_z)``, the frame turned by
``omega = a e_x + b e_z`` (out-of-plane bending and twist), the tip's sideways shift and
the moment's out-of-plane components (base frame).  From ``integrate_free._free_rhs`` at
``kx = kappa_s``, ``ky = 0``, ``F = (F_x, 0, F_z)``, ``M = M_y e_y``:

    a' = -kappa_s b - d ky,   b' = kappa_s a,   dp_y' = -lam a,
    dM_x' = lam (a F_z + e_z,z dF_y),   dM_z' = -lam (a F_x + e_z,x dF_y),
    d ky = (dM . e_x + M_y b) / j22,   j22 = -sum w dF/de a_y^2

(the section's out-of-plane row, Eq. 15: decoupled from Eqs. 13-14 by the symmetry).  A
direction may move the distal force sideways (``dF[1]``); pressures move nothing out of
the plane.  These rows give the stability index its out-of-plane part at the cost of the
planar integration (``maslov``).
"""
import math

from .jit import njit
from .law import law_eval_right
from .layout import NY
from .tangent_common import cable_tangent, inplane_section_tangent

NP = 4      # planar tangent rows: theta, x, z, M_y


NO = 5      # out-of-plane rows (4-8): a, b, dp_y, dM_x, dM_z


@njit
def planar_start(T):
    """Base tangents ``T.Y0`` (the base moment M_y is the first direction, a base rotation
    ``d theta`` row 0; out of the plane ``a``, ``b``, ``dM_x``, ``dM_z``)."""
    for i in range(NY):
        for d in range(T.nd):
            T.Y[i, d] = T.Y0[i, d]


@njit(inline=True)
def planar_stage_rows(T, c, Kin):
    """``T.Yt`` <- ``T.Y + c Kin``: the in-plane rows of the first ``T.n_in`` directions,
    the out-of-plane rows of the others."""
    for d in range(T.nd):
        r0, r1 = (0, NP) if d < T.n_in else (NP, NP + NO)
        for i in range(r0, r1):
            T.Yt[i, d] = T.Y[i, d] + c * Kin[i, d]


@njit(inline=True)
def planar_rk_step(T, hj):
    """``T.Y += h/6 (K1 + 2 K2 + 2 K3 + K4)`` on the rows :func:`planar_stage_rows` keeps."""
    K = T.K
    s6 = hj / 6.0
    for d in range(T.nd):
        r0, r1 = (0, NP) if d < T.n_in else (NP, NP + NO)
        for i in range(r0, r1):
            T.Y[i, d] += s6 * (K[0, i, d] + 2.0 * K[1, i, d] + 2.0 * K[2, i, d] + K[3, i, d])


@njit(inline=True)
def planar_rhs(law_id, lc, a0, a1, an, p, w, pv, t0, t2, f0, f2, my, T, c, Kin, Kout):
    """``Kout`` <- d(rhs)/d(direction) at a stage with tangent direction ``(sin, cos)`` of
    theta = ``(t0, t2)``, section state ``pv`` (lam, kap and the section Jacobian the
    solve converged with, ``integrate_plane._stage``), distal force ``(f0, f2)`` and moment
    ``my`` [N m], for the stage tangent ``T.Y + c Kin``.  The law is evaluated again only
    where a direction moves a pressure (dF/dP); the unknowns' tangents alone (exact
    Newton) cost no law evaluation.  Returns False for a singular section."""
    nd, n_in = T.nd, T.n_in
    Yt, dF, dP, dfp = T.Yt, T.dF, T.dP, T.dfp
    planar_stage_rows(T, c, Kin)
    lam, kap, j00, j01, j11, j22 = pv[0], pv[1], pv[2], pv[3], pv[4], pv[7]
    moves_p = n_in > T.n_u
    if moves_p:
        for i in range(a0, a1):
            dfp[i] = w[i] * law_eval_right(law_id, lc, lam - 1.0 - an[i] * kap, p[i])[2]
    det = j00 * j11 + j01 * j01
    if det == 0.0 or not math.isfinite(det):
        return False
    if nd > n_in:
        if j22 == 0.0 or not math.isfinite(j22):
            return False
        for d in range(n_in, nd):
            a, b, dmx, dmz = Yt[4, d], Yt[5, d], Yt[7, d], Yt[8, d]
            dky = (dmx * t2 - dmz * t0 + my * b) / j22       # e_x = (t2, 0, -t0)
            Kout[4, d] = -kap * b - dky
            Kout[5, d] = kap * a
            Kout[6, d] = -lam * a
            Kout[7, d] = lam * (a * f2 + t2 * dF[1, d])
            Kout[8, d] = -lam * (a * f0 + t0 * dF[1, d])
    cy = t2 * f0 - t0 * f2                   # (e_t x F)_y
    for d in range(n_in):
        dth = Yt[0, d]
        dt0, dt2 = t2 * dth, -t0 * dth
        b0 = f0 * dt0 + f2 * dt2 + dF[0, d] * t0 + dF[2, d] * t2
        dl, dk = inplane_section_tangent(dfp, dP, d, a0, a1, an, moves_p, j00, j01, j11, det,
                                         b0, -Yt[3, d])
        Kout[0, d] = dk
        Kout[1, d] = dl * t0 + lam * dt0
        Kout[2, d] = dl * t2 + lam * dt2
        Kout[3, d] = -(dl * cy + lam * (dt2 * f0 + t2 * dF[0, d] - dt0 * f2 - t0 * dF[2, d]))
    return True


@njit(inline=True)
def planar_record(T, j, t0, t2):
    """Node ``j``'s tangents in the free kernel's layout (p, e_x, e_y, e_z, M), with the
    frame e_x = (cos, 0, -sin), e_z = (sin, 0, cos) of theta (skipped without node rows);
    out of the plane de_x = b e_y, de_y = a e_z - b e_x, de_z = -a e_y."""
    if T.node.shape[0] == 0:
        return
    N, Y = T.node, T.Y
    for d in range(T.n_in, T.nd):
        a, b = Y[4, d], Y[5, d]
        for i in range(NY):
            N[j, i, d] = 0.0
        N[j, 1, d] = Y[6, d]
        N[j, 4, d] = b
        N[j, 6, d] = a * t0 - b * t2
        N[j, 8, d] = a * t2 + b * t0
        N[j, 10, d] = -a
        N[j, 12, d] = Y[7, d]
        N[j, 14, d] = Y[8, d]
    for d in range(T.n_in):
        dth = Y[0, d]
        for i in range(NY):
            N[j, i, d] = 0.0
        N[j, 0, d] = Y[1, d]
        N[j, 2, d] = Y[2, d]
        N[j, 3, d] = -t0 * dth
        N[j, 5, d] = -t2 * dth
        N[j, 9, d] = t2 * dth
        N[j, 11, d] = -t0 * dth
        N[j, 13, d] = Y[3, d]


@njit
def planar_residual(n_f, t0, t2, px, pz, alpha, f_loc, cab_t, cab_a, T):
    """Tangent of ``integrate_plane._residual`` for a planar arm (tip direction ``(t0, t2)``, tip
    point ``(px, pz)``): rows M_y mismatch, then the x and z tip-force mismatch."""
    Y = T.Y
    for d in range(T.n_in, T.nd):       # out of the plane: no in-plane residual moves
        for i in range(T.dres.shape[0]):
            T.dres[i, d] = 0.0
    for d in range(T.n_in):
        T.dres[0, d] = Y[3, d]
        if n_f == 0:
            continue
        dth = Y[0, d]
        dft0 = alpha * (-t0 * f_loc[0] + t2 * f_loc[2]) * dth
        dft2 = alpha * (-t2 * f_loc[0] - t0 * f_loc[2]) * dth
        c0, _c1, c2 = cable_tangent(alpha, cab_t, cab_a, px, 0.0, pz, Y[1, d], 0.0, Y[2, d])
        dft0 += c0
        dft2 += c2
        T.dres[1, d] = T.dFV[0, d] - dft0
        T.dres[2, d] = T.dFV[2, d] - dft2
