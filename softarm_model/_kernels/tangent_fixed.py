# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Variational equations of the fixed-bend-plane kernel (``integrate_plane.integrate`` on a
spatial arm: the paper's single bend plane per segment).

Within segment k the state is the in-plane angle ``theta``, the in-plane point
``(xp, zp)`` (both in the segment's bend-plane frame ``R_b = R_k Rz(theta_b)``) and the
moment ``M`` (base frame); the segment's base frame ``R_k``, origin ``p_k`` and bend angle
``theta_b`` are fixed along it.  For every direction of a :class:`~.layout.Tangent`:

* ``T.Y`` rows 0-5 hold ``d(theta, xp, zp, M)``; ``T.S`` holds the segment tangents
  ``dR_k`` (rows 0-8, by column), ``dp_k`` (9-11), ``dR_b`` (12-20) and ``dtheta_b`` (21).
* At a segment base the three section equations (Eqs. 13-15) fix ``(lam, kx, ky)`` and so
  ``theta_b = atan2(ky, kx)``: ``J3 dv = (dN, -dM.e_y, dM.e_x) - dR/dP dP`` with the loads'
  tangents in the moving frame ``R_k``.
* Along the segment the in-plane pair (Eqs. 13, 14) is linearized as in
  ``tangent_planar``, plus the turn of the plane: the actuators' in-plane offsets
  ``a_n = a_x cos(theta_b) + a_y sin(theta_b)`` move with ``theta_b``.
* Each RK4 stage is differentiated at its own state (the derivative of the discrete map).

Node tangents are written in the free kernel's layout (p, e_x, e_y, e_z, M).
"""
import math

from .jit import njit
from .law import law_eval_right
from .layout import NY
from .tangent_common import (
    cable_tangent,
    inplane_section_tangent,
    pressure_terms3,
    section_inverse3,
    stage_rows,
    tip_moment_mismatch,
)

NF = 6      # fixed-plane tangent rows: theta, xp, zp, M (3)


@njit
def fixed_start(T):
    """Base tangents ``T.Y0``: the base-moment unknowns M_x, M_y are the first two
    directions (``layout.tangent``); the base frame and origin do not move."""
    for i in range(NY):
        for d in range(T.nd):
            T.Y[i, d] = T.Y0[i, d]
    for i in range(T.S.shape[0]):
        for d in range(T.nd):
            T.S[i, d] = 0.0


@njit(inline=True)
def _dot3(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@njit
def fixed_segment_base(T, law_id, lc, a0, a1, ax, ay, w, p, rk, m0, m1, m2, f0, f1, f2,
                       lam, kx, ky, cb, sb):
    """Tangent of the bend angle ``theta_b`` fixed at a segment base (3-D section solve at
    ``(lam, kx, ky)``), then ``dR_b = dR_k Rz + R_k dRz``; resets the in-segment rows.
    Returns False for a singular section."""
    nd, S, Y, dF, dP = T.nd, T.S, T.Y, T.dF, T.dP
    ok, _q00, _q01, _q02, q10, q11, q12, q20, q21, q22 = section_inverse3(
        law_id, lc, a0, a1, ax, ay, p, w, lam, kx, ky, T.dfp)
    if not ok:
        return False
    k2 = kx * kx + ky * ky
    for d in range(nd):
        # dN = dF . e_z + F . de_z,  dm_x = dM . e_x + M . de_x,  dm_y likewise.
        dn = (_dot3(dF[0, d], dF[1, d], dF[2, d], rk[0, 2], rk[1, 2], rk[2, 2])
              + _dot3(f0, f1, f2, S[6, d], S[7, d], S[8, d]))
        dmx = (_dot3(Y[3, d], Y[4, d], Y[5, d], rk[0, 0], rk[1, 0], rk[2, 0])
               + _dot3(m0, m1, m2, S[0, d], S[1, d], S[2, d]))
        dmy = (_dot3(Y[3, d], Y[4, d], Y[5, d], rk[0, 1], rk[1, 1], rk[2, 1])
               + _dot3(m0, m1, m2, S[3, d], S[4, d], S[5, d]))
        b0, b1, b2 = pressure_terms3(T.dfp, dP, d, a0, a1, ax, ay, dn, -dmy, dmx)
        dkx = q10 * b0 + q11 * b1 + q12 * b2
        dky = q20 * b0 + q21 * b1 + q22 * b2
        dtb = (kx * dky - ky * dkx) / k2 if math.sqrt(k2) > 1e-12 else 0.0
        S[21, d] = dtb
        for r in range(3):
            rb0 = rk[r, 0] * cb + rk[r, 1] * sb
            rb1 = -rk[r, 0] * sb + rk[r, 1] * cb
            S[12 + r, d] = S[r, d] * cb + S[3 + r, d] * sb + rb1 * dtb
            S[15 + r, d] = -S[r, d] * sb + S[3 + r, d] * cb - rb0 * dtb
            S[18 + r, d] = S[6 + r, d]
        Y[0, d] = 0.0
        Y[1, d] = 0.0
        Y[2, d] = 0.0
    return True


@njit
def fixed_rhs(law_id, lc, a0, a1, an, ax, ay, cb, sb, p, w, pv, rkb, th, m0, m1, m2, f0, f1,
              f2, T, c, Kin, Kout):
    """``Kout`` <- d(rhs)/d(direction) at a stage (angle ``th``, moment ``m``, distal force
    ``f``, section state ``pv`` from ``integrate_plane._stage``) for the stage tangent
    ``T.Y + c Kin``.  Returns False for a singular section."""
    nd, S, Yt, dF, dP = T.nd, T.S, T.Yt, T.dF, T.dP
    stage_rows(T, NF, c, Kin)
    lam, kap, j00, j01, j11 = pv[0], pv[1], pv[2], pv[3], pv[4]
    det = j00 * j11 + j01 * j01
    if det == 0.0 or not math.isfinite(det):
        return False
    # Per unit d theta_b: the in-plane residual's change as the offsets a_n turn.
    g0 = 0.0
    g1 = 0.0
    moves_p = nd > T.n_u
    for i in range(a0, a1):
        e = lam - 1.0 - an[i] * kap
        fi, dfe, dfdp = law_eval_right(law_id, lc, e, p[i])
        perp = -ax[i] * sb + ay[i] * cb
        g0 -= w[i] * dfe * kap * perp
        g1 += w[i] * (-dfe * kap * perp * an[i] + fi * perp)
        if moves_p:
            T.dfp[i] = w[i] * dfdp
    s, co = math.sin(th), math.cos(th)
    t0 = rkb[0, 0] * s + rkb[0, 2] * co
    t1 = rkb[1, 0] * s + rkb[1, 2] * co
    t2 = rkb[2, 0] * s + rkb[2, 2] * co
    p0 = rkb[0, 0] * co - rkb[0, 2] * s
    p1 = rkb[1, 0] * co - rkb[1, 2] * s
    p2 = rkb[2, 0] * co - rkb[2, 2] * s
    cx = t1 * f2 - t2 * f1
    cy = t2 * f0 - t0 * f2
    cz = t0 * f1 - t1 * f0
    for d in range(nd):
        dth = Yt[0, d]
        dt0 = S[12, d] * s + S[18, d] * co + p0 * dth
        dt1 = S[13, d] * s + S[19, d] * co + p1 * dth
        dt2 = S[14, d] * s + S[20, d] * co + p2 * dth
        dn = (_dot3(dF[0, d], dF[1, d], dF[2, d], t0, t1, t2)
              + _dot3(f0, f1, f2, dt0, dt1, dt2))
        dmb = (_dot3(Yt[3, d], Yt[4, d], Yt[5, d], rkb[0, 1], rkb[1, 1], rkb[2, 1])
               + _dot3(m0, m1, m2, S[15, d], S[16, d], S[17, d]))
        dtb = S[21, d]
        dl, dk = inplane_section_tangent(T.dfp, dP, d, a0, a1, an, moves_p, j00, j01, j11,
                                         det, dn - g0 * dtb, -dmb - g1 * dtb)
        Kout[0, d] = dk
        Kout[1, d] = dl * s + lam * co * dth
        Kout[2, d] = dl * co - lam * s * dth
        df0, df1, df2 = dF[0, d], dF[1, d], dF[2, d]
        Kout[3, d] = -(dl * cx + lam * ((dt1 * f2 + t1 * df2) - (dt2 * f1 + t2 * df1)))
        Kout[4, d] = -(dl * cy + lam * ((dt2 * f0 + t2 * df0) - (dt0 * f2 + t0 * df2)))
        Kout[5, d] = -(dl * cz + lam * ((dt0 * f1 + t0 * df1) - (dt1 * f0 + t1 * df0)))
    return True


@njit
def _frame_tangent(T, d, rkb, cb, sb, th, out):
    """``out`` (9,) <- d(section frame rkb Ry(th) Rz(-theta_b)) by columns, direction d."""
    S = T.S
    s, c = math.sin(th), math.cos(th)
    dth, dtb = T.Y[0, d], S[21, d]
    for r in range(3):
        en = rkb[r, 0] * c - rkb[r, 2] * s
        et = rkb[r, 0] * s + rkb[r, 2] * c
        eb = rkb[r, 1]
        den = S[12 + r, d] * c - S[18 + r, d] * s - et * dth
        det_ = S[12 + r, d] * s + S[18 + r, d] * c + en * dth
        deb = S[15 + r, d]
        o0 = en * cb - eb * sb
        o1 = en * sb + eb * cb
        out[r] = den * cb - deb * sb - o1 * dtb
        out[3 + r] = den * sb + deb * cb + o0 * dtb
        out[6 + r] = det_


@njit
def fixed_record(T, j, rkb, cb, sb, th, xp, zp, scratch):
    """Node ``j``'s tangents in the free kernel's layout (skipped without node rows)."""
    if T.node.shape[0] == 0:
        return
    S, Y, N = T.S, T.Y, T.node
    for d in range(T.nd):
        _frame_tangent(T, d, rkb, cb, sb, th, scratch)
        for r in range(3):
            N[j, r, d] = (S[9 + r, d] + S[12 + r, d] * xp + rkb[r, 0] * Y[1, d]
                          + S[18 + r, d] * zp + rkb[r, 2] * Y[2, d])
            N[j, 3 + r, d] = scratch[r]
            N[j, 6 + r, d] = scratch[3 + r]
            N[j, 9 + r, d] = scratch[6 + r]
            N[j, 12 + r, d] = Y[3 + r, d]


@njit
def fixed_segment_end(T, rkb, cb, sb, th, xp, zp, scratch):
    """The next segment's base frame and origin tangents (``dR_k``, ``dp_k``)."""
    S, Y = T.S, T.Y
    for d in range(T.nd):
        _frame_tangent(T, d, rkb, cb, sb, th, scratch)
        for r in range(3):
            S[9 + r, d] = (S[9 + r, d] + S[12 + r, d] * xp + rkb[r, 0] * Y[1, d]
                           + S[18 + r, d] * zp + rkb[r, 2] * Y[2, d])
        for r in range(9):
            S[r, d] = scratch[r]


@njit
def fixed_residual(n_f, rt, pt, m0, m1, m2, alpha, qm, qm_loc, f_loc, cab_t, cab_a, T):
    """Tangent of ``integrate_plane._residual`` (n_m = 2): the tip moment mismatch along the tip
    frame's e_x, e_y, then the tip-force mismatch; uses the tip frame and origin tangents
    in ``T.S`` (rows 0-8, 9-11, after the last segment)."""
    S, Y = T.S, T.Y
    v0, v1, v2 = tip_moment_mismatch(m0, m1, m2, alpha, qm, qm_loc, rt)
    for d in range(T.nd):
        dd0 = Y[3, d] - alpha * (S[0, d] * qm_loc[0] + S[3, d] * qm_loc[1] + S[6, d] * qm_loc[2])
        dd1 = Y[4, d] - alpha * (S[1, d] * qm_loc[0] + S[4, d] * qm_loc[1] + S[7, d] * qm_loc[2])
        dd2 = Y[5, d] - alpha * (S[2, d] * qm_loc[0] + S[5, d] * qm_loc[1] + S[8, d] * qm_loc[2])
        T.dres[0, d] = (_dot3(dd0, dd1, dd2, rt[0, 0], rt[1, 0], rt[2, 0])
                        + _dot3(v0, v1, v2, S[0, d], S[1, d], S[2, d]))
        T.dres[1, d] = (_dot3(dd0, dd1, dd2, rt[0, 1], rt[1, 1], rt[2, 1])
                        + _dot3(v0, v1, v2, S[3, d], S[4, d], S[5, d]))
        if n_f == 0:
            continue
        dft0 = alpha * (S[0, d] * f_loc[0] + S[3, d] * f_loc[1] + S[6, d] * f_loc[2])
        dft1 = alpha * (S[1, d] * f_loc[0] + S[4, d] * f_loc[1] + S[7, d] * f_loc[2])
        dft2 = alpha * (S[2, d] * f_loc[0] + S[5, d] * f_loc[1] + S[8, d] * f_loc[2])
        c0, c1, c2 = cable_tangent(alpha, cab_t, cab_a, pt[0], pt[1], pt[2], S[9, d],
                                   S[10, d], S[11, d])
        dft0 += c0
        dft1 += c1
        dft2 += c2
        T.dres[2, d] = T.dFV[0, d] - dft0
        T.dres[3, d] = T.dFV[1, d] - dft1
        T.dres[4, d] = T.dFV[2, d] - dft2
