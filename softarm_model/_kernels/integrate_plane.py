# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Numerical kernels of the segment model (scalar loops in numba's Python subset).

Formulation (base curve, Section 3.1):

* Cross-section equilibrium (Eqs. 7, 13-15): with stretch ``lam`` and curvature vector
  ``kappa`` the actuator strains are ``e_i = lam - 1 - a_i . kappa``; the actuator forces
  must carry the axial force ``N = F_d . e_t`` (Eq. 10/13) and the moment
  ``sum F_i a_i = e_t x M`` (Eqs. 11, 14, 15; ``M`` is the moment of the distal loads about
  the section).  At a spatial segment's base all three equations fix ``lam``, the
  curvature and the bend plane ``theta_b``; along the segment the plane is held and the
  in-plane pair (Eqs. 13, 14) is solved (the single-bend-plane assumption; the neglected
  Eq. 15 residual is recorded).
* Kinematics (Eqs. 2-4): ``theta' = kappa_s``, ``(x', z')' = lam (sin, cos) theta``,
  cross-section frames rotate about the bend axis only.
* Loads (Eqs. 10-12): the moment of the distal loads obeys ``M' = -lam e_t x F_d(s)``
  with ``F_d(s)`` the resultant of all loads distal of ``s``.  Shooting from the base on
  the unknown base moment (and the shape-dependent tip force of cables and follower
  loads) until the tip moment matches the applied one; RK4 in s, Newton/Broyden on the
  shooting unknowns, safeguarded Newton for each section.
"""
import math

from .jit import njit
from .law import law_eval
from .tangent_common import rk_step, tip_moment_mismatch
from .tangent_fixed import (
    NF,
    fixed_record,
    fixed_residual,
    fixed_rhs,
    fixed_segment_base,
    fixed_segment_end,
    fixed_start,
)
from .tangent_planar import (
    planar_record,
    planar_residual,
    planar_rhs,
    planar_rk_step,
    planar_start,
)

LOCAL_MAX_ITER = 60
LOCAL_TOL = 1e-10      # N (moment residual divided by the largest actuator offset)

ST_OK = 0
ST_LOCAL_FAIL = 1       # a cross-section has no equilibrium within the law's strain bounds
ST_NONFINITE = 2


@njit
def _section_residual(law_id, lc, a0, a1, bx, by, p, w, n_v, v0, v1, v2, N, T1, T2):
    """Residual and Jacobian of the cross-section equations at (lam, k1, k2)."""
    r0, r1, r2 = -N, -T1, -T2
    j00 = 0.0
    j01 = 0.0
    j02 = 0.0
    j11 = 0.0
    j12 = 0.0
    j22 = 0.0
    for i in range(a0, a1):
        byi = by[i] if n_v == 3 else 0.0
        e = v0 - 1.0 - bx[i] * v1 - byi * v2
        f, df, _dp, _reg = law_eval(law_id, lc, e, p[i])
        wf = w[i] * f
        wd = w[i] * df
        r0 += wf
        r1 += wf * bx[i]
        r2 += wf * byi
        j00 += wd
        j01 -= wd * bx[i]
        j02 -= wd * byi
        j11 -= wd * bx[i] * bx[i]
        j12 -= wd * bx[i] * byi
        j22 -= wd * by[i] * by[i]     # n_v = 2 too: the out-of-plane stiffness (tangents)
    return r0, r1, r2, j00, j01, j02, j11, j12, j22


@njit
def _solve3(j00, j01, j02, j11, j12, j22, r0, r1, r2, n_v):
    """Newton step -J^-1 r for the section Jacobian (rows j = [[a, b], [-b^T, C]])."""
    a10, a20, a21 = -j01, -j02, j12
    if n_v == 2:
        det = j00 * j11 - j01 * a10
        if det == 0.0 or not math.isfinite(det):
            return 0.0, 0.0, 0.0, False
        return (-(r0 * j11 - j01 * r1) / det, -(j00 * r1 - a10 * r0) / det, 0.0, True)
    det = (j00 * (j11 * j22 - j12 * a21) - j01 * (a10 * j22 - j12 * a20)
           + j02 * (a10 * a21 - j11 * a20))
    if det == 0.0 or not math.isfinite(det):
        return 0.0, 0.0, 0.0, False
    d0 = (r0 * (j11 * j22 - j12 * a21) - j01 * (r1 * j22 - j12 * r2)
          + j02 * (r1 * a21 - j11 * r2))
    d1 = (j00 * (r1 * j22 - j12 * r2) - r0 * (a10 * j22 - j12 * a20)
          + j02 * (a10 * r2 - r1 * a20))
    d2 = (j00 * (j11 * r2 - r1 * a21) - j01 * (a10 * r2 - r1 * a20)
          + r0 * (a10 * a21 - j11 * a20))
    return -d0 / det, -d1 / det, -d2 / det, True


@njit
def section_solve(law_id, lc, lo, hi, a0, a1, bx, by, p, w, amax, n_v, N, T1, T2,
                  v0, v1, v2):
    """Solve the cross-section equilibrium for (lam, k1[, k2]) by safeguarded Newton.

    ``bx``/``by`` are the actuator offsets along the curvature components (in-plane
    normal offset for n_v = 2; cross-section x, y for n_v = 3).  Strains stay within
    [lo, hi]; returns (v0, v1, v2, ok, iterations, j00, j01, j11, j22) with the in-plane
    Jacobian entries at the solution (used to predict the next section's state) and
    ``j22 = -sum w dF/de by^2`` (for n_v = 2 the out-of-plane bending stiffness of an
    in-plane section, which the planar kernel's out-of-plane tangents need).
    """
    for i in range(a0, a1):
        e = v0 - 1.0 - bx[i] * v1 - (by[i] * v2 if n_v == 3 else 0.0)
        if not lo < e < hi:
            v0, v1, v2 = 1.0, 0.0, 0.0       # a guess outside the strain bounds: restart
            break
    r0, r1, r2, j00, j01, j02, j11, j12, j22 = _section_residual(
        law_id, lc, a0, a1, bx, by, p, w, n_v, v0, v1, v2, N, T1, T2)
    norm = abs(r0) + (abs(r1) + abs(r2)) / amax
    kinked = False      # the Jacobian was taken across a kink of the law (see below)
    for it in range(LOCAL_MAX_ITER):
        if norm < LOCAL_TOL:
            return v0, v1, v2, True, it, j00, j01, j11, j22
        d0, d1, d2, good = _solve3(j00, j01, j02, j11, j12, j22, r0, r1, r2, n_v)
        if not good:
            return v0, v1, v2, False, it, j00, j01, j11, j22
        # Largest fraction of the step that keeps every strain inside [lo, hi].
        t = 1.0
        for i in range(a0, a1):
            byi = by[i] if n_v == 3 else 0.0
            e = v0 - 1.0 - bx[i] * v1 - byi * v2
            de = d0 - bx[i] * d1 - byi * d2
            if de < 0.0 and e + t * de < lo:
                t = max(0.0, 0.999 * (lo - e) / de)
            elif de > 0.0 and e + t * de > hi:
                t = max(0.0, 0.999 * (hi - e) / de)
        if t < 1e-14:
            return v0, v1, v2, False, it, j00, j01, j11, j22
        accepted = False
        for _ls in range(30):
            w0, w1, w2 = v0 + t * d0, v1 + t * d1, v2 + t * d2
            q = _section_residual(law_id, lc, a0, a1, bx, by, p, w, n_v, w0, w1, w2,
                                  N, T1, T2)
            qnorm = abs(q[0]) + (abs(q[1]) + abs(q[2])) / amax
            if qnorm < norm or qnorm < LOCAL_TOL:
                accepted = True
                break
            t *= 0.5
        if not accepted and not kinked:
            # F(strain) has kinks (region boundaries; at 0 Pa the tension/compression one
            # at zero strain, where every actuator of a straight arm sits): a Newton step
            # taken with the slopes on one side can fail to descend for the slopes it
            # meets on the other.  Take the Jacobian a hair along the step instead (the
            # one-sided derivative in its direction) and step again, once per iterate.
            big = 0.0
            for i in range(a0, a1):
                byi = by[i] if n_v == 3 else 0.0
                big = max(big, abs(d0 - bx[i] * d1 - byi * d2))
            if big > 0.0 and math.isfinite(big):
                eta = 1e-9 / big
                q = _section_residual(law_id, lc, a0, a1, bx, by, p, w, n_v, v0 + eta * d0,
                                      v1 + eta * d1, v2 + eta * d2, N, T1, T2)
                j00, j01, j02, j11, j12, j22 = q[3], q[4], q[5], q[6], q[7], q[8]
                kinked = True
                continue
        if not accepted:
            step = abs(d0) + (abs(d1) + abs(d2)) * amax
            return v0, v1, v2, step < 1e-13, it, j00, j01, j11, j22
        kinked = False
        v0, v1, v2 = w0, w1, w2
        r0, r1, r2, j00, j01, j02, j11, j12, j22 = q
        norm = qnorm
    return v0, v1, v2, norm < 1e3 * LOCAL_TOL, LOCAL_MAX_ITER, j00, j01, j11, j22


@njit
def _rot_bend(rk, cb, sb, out):
    """``out`` <- rk @ Rz(theta_b): the bend-plane frame {e_n0, e_b, e_t0} of a segment."""
    for i in range(3):
        out[i, 0] = rk[i, 0] * cb + rk[i, 1] * sb
        out[i, 1] = -rk[i, 0] * sb + rk[i, 1] * cb
        out[i, 2] = rk[i, 2]


@njit
def _section_frame(rkb, cb, sb, th, out):
    """Cross-section frame rkb @ Ry(th) @ Rz(-theta_b) (torsion-free, Eq. 3)."""
    c, s = math.cos(th), math.sin(th)
    for i in range(3):
        en = rkb[i, 0] * c - rkb[i, 2] * s    # bent normal
        et = rkb[i, 0] * s + rkb[i, 2] * c    # tangent
        eb = rkb[i, 1]
        out[i, 0] = en * cb - eb * sb
        out[i, 1] = en * sb + eb * cb
        out[i, 2] = et


@njit
def _stage(law_id, lc, lo, hi, a0, a1, an, ay, p, w, amax, rkb, th, m0, m1, m2,
           f0, f1, f2, prev):
    """Derivatives (theta', x', z', M') at one RK stage, with the section solve.

    ``prev`` = (lam, kap, j00, j01, j11, N, T, j22) of a nearby solved section: the guess
    is its Newton prediction for this section's targets.
    """
    st, ct = math.sin(th), math.cos(th)
    t0 = rkb[0, 0] * st + rkb[0, 2] * ct
    t1 = rkb[1, 0] * st + rkb[1, 2] * ct
    t2 = rkb[2, 0] * st + rkb[2, 2] * ct
    nax = f0 * t0 + f1 * t1 + f2 * t2
    mb = m0 * rkb[0, 1] + m1 * rkb[1, 1] + m2 * rkb[2, 1]
    lam, kap, a, b, c, pn, pt, _e = prev
    dn, dt = nax - pn, -mb - pt
    det = a * c + b * b
    if det != 0.0:
        lam += (dn * c - b * dt) / det
        kap += (a * dt + b * dn) / det
    lam, kap, _z, ok, _it, a, b, c, e = section_solve(law_id, lc, lo, hi, a0, a1, an, ay, p,
                                                      w, amax, 2, nax, -mb, 0.0, lam, kap, 0.0)
    if not ok:
        lam, kap, _z, ok, _it, a, b, c, e = section_solve(law_id, lc, lo, hi, a0, a1, an, ay,
                                                          p, w, amax, 2, nax, -mb, 0.0,
                                                          prev[0], prev[1], 0.0)
    dm0 = -lam * (t1 * f2 - t2 * f1)
    dm1 = -lam * (t2 * f0 - t0 * f2)
    dm2 = -lam * (t0 * f1 - t1 * f0)
    return ok, (lam, kap, a, b, c, nax, -mb, e), kap, lam * st, lam * ct, dm0, dm1, dm2, nax


@njit
def _record(j, rkb, cb, sb, pk, th, xp, zp, lam, kap, m0, m1, m2, nax, pos, rot, lam_o, kap_o,
            mom, nax_o):
    """Store node ``j``: pose and section state (actuators follow in ``actuator_pass``)."""
    for i in range(3):
        pos[j, i] = pk[i] + rkb[i, 0] * xp + rkb[i, 2] * zp
    _section_frame(rkb, cb, sb, th, rot[j])
    lam_o[j] = lam
    kap_o[j] = kap
    mom[j, 0], mom[j, 1], mom[j, 2] = m0, m1, m2
    nax_o[j] = nax


@njit
def actuator_pass(law_id, lc, free, seg_f, seg_st, thb, fx, fy, fp, rot, lam_o, kap_o, curv,
                  mom, strain, force, region, bpr):
    """Every actuator's strain, force and region per node, and the section moment imbalance
    ``|sum F_i a_i - (-M . e_y, M . e_x)|`` along s (Eqs. 14-15): in the fixed plane this is
    the Eq. 15 residual the single-bend-plane assumption neglects; in the free plane it is
    the section solves' own residual.  Fixed mode first writes the curvature vector
    ``kappa (cos theta_b, sin theta_b)``.  Off a node's segment an actuator has strain and
    force 0 and region -1 (it does not cross that section).  Run once on the final shape."""
    n_seg = len(seg_st) - 1
    strain[:, :] = 0.0
    force[:, :] = 0.0
    region[:, :] = -1
    for k in range(n_seg):
        cb, sb = math.cos(thb[k]), math.sin(thb[k])
        last = seg_st[k + 1] + 1 if k == n_seg - 1 else seg_st[k + 1]
        for j in range(seg_st[k], last):
            if not free:
                curv[j, 0], curv[j, 1] = kap_o[j] * cb, kap_o[j] * sb
            lam, kx, ky = lam_o[j], curv[j, 0], curv[j, 1]
            rx, ry = 0.0, 0.0
            for i in range(3):
                rx += mom[j, i] * rot[j, i, 1]
                ry -= mom[j, i] * rot[j, i, 0]
            for i in range(seg_f[k], seg_f[k + 1]):
                e = lam - 1.0 - fx[i] * kx - fy[i] * ky
                f, _d, _dp, reg = law_eval(law_id, lc, e, fp[i])
                strain[j, i], force[j, i], region[j, i] = e, f, reg
                rx += f * fx[i]
                ry += f * fy[i]
            bpr[j] = math.hypot(rx, ry)


@njit(inline=True)
def _dir(rkb, th):
    """(sin, cos) of the world tangent angle of a planar arm at ``th`` in frame ``rkb``."""
    s, c = math.sin(th), math.cos(th)
    return rkb[0, 0] * s + rkb[0, 2] * c, rkb[2, 0] * s + rkb[2, 2] * c


@njit(inline=True)
def _tstage(T, law_id, lc, a0, a1, an, p, w, rkb, th, pv, f0, f2, my, c, k_in, k_out):
    """The planar stage tangent ``T.K[k_out]`` at ``th`` (section state ``pv``, moment
    ``my``)."""
    t0, t2 = _dir(rkb, th)
    return planar_rhs(law_id, lc, a0, a1, an, p, w, pv, t0, t2, f0, f2, my, T, c, T.K[k_in],
                      T.K[k_out])


@njit
def integrate(u, A, O, res):
    """Integrate the arm from the base for shooting unknowns ``u`` (fixed bend plane).

    ``A`` is a :class:`~.layout.ShootIn`, ``O`` a :class:`~.layout.NodeOut`; fills the
    outputs and ``res``.  With ``A.tg.nd > 0`` it also integrates the variational equations
    (``tangent_planar`` on a planar arm, ``tangent_fixed`` on a spatial one): node
    tangents and the residual's.
    Returns (status, node index of a failed section solve or -1).
    """
    n_m, n_f, law_id, lc, lo, hi = A.n_m, A.n_f, A.law_id, A.lc, A.lo, A.hi
    seg_a, ax, ay, aw, amaxs, p, seg_st, h = (A.seg_a, A.ax, A.ay, A.aw, A.amaxs, A.p,
                                              A.seg_st, A.h)
    fa, fm, fb, alpha, spatial, an = A.fa, A.fm, A.fb, A.alpha, A.spatial, A.an
    pos, rot, lam_o, kap_o, mom, nax_o, thb = O.pos, O.rot, O.lam, O.kap, O.mom, O.nax, O.thb
    T = A.tg
    tg = T.nd > 0 and not spatial       # planar tangents
    tf = T.nd > 0 and spatial           # fixed-plane tangents
    S = A.scr                           # frames and scratch: no arrays created here
    scr = S[0:9]
    rk = S[9:18].reshape((3, 3))        # the segment's base frame
    rkb = S[18:27].reshape((3, 3))      # its bend-plane frame
    tmp = S[27:36].reshape((3, 3))      # the next segment's base frame
    pk = S[36:39]                       # the segment's base point
    if tg:
        planar_start(T)
    if tf:
        fixed_start(T)
    m0, m1, m2 = 0.0, 0.0, 0.0
    if n_m == 1:
        m1 = u[0]
    else:
        m0, m1 = u[0], u[1]
    fv0, fv1, fv2 = 0.0, 0.0, 0.0
    if n_f == 2:
        fv0, fv2 = u[n_m], u[n_m + 1]
    elif n_f == 3:
        fv0, fv1, fv2 = u[n_m], u[n_m + 1], u[n_m + 2]
    for i in range(3):
        pk[i] = 0.0
        for k in range(3):
            rk[i, k] = 1.0 if i == k else 0.0
    lam, kap = 1.0, 0.0
    tb = 0.0
    n_seg = len(seg_a) - 1
    for k in range(n_seg):
        a0, a1, amax = seg_a[k], seg_a[k + 1], amaxs[k]
        j0 = seg_st[k]
        f0 = alpha * fa[j0, 0] + fv0
        f1 = alpha * fa[j0, 1] + fv1
        f2 = alpha * fa[j0, 2] + fv2
        if spatial:
            # Cross-section frame components of N and e_t x M at the segment base.
            nax = f0 * rk[0, 2] + f1 * rk[1, 2] + f2 * rk[2, 2]
            mx = m0 * rk[0, 0] + m1 * rk[1, 0] + m2 * rk[2, 0]
            my = m0 * rk[0, 1] + m1 * rk[1, 1] + m2 * rk[2, 1]
            kx, ky = kap * math.cos(tb), kap * math.sin(tb)
            lam, kx, ky, ok, _i, _a, _b, _c, _e = section_solve(
                law_id, lc, lo, hi, a0, a1, ax, ay, p, aw, amax, 3, nax, -my, mx, lam, kx, ky)
            if not ok:
                return ST_LOCAL_FAIL, j0
            kap = math.hypot(kx, ky)
            if kap > 1e-12:
                tb = math.atan2(ky, kx)
        cb, sb = math.cos(tb), math.sin(tb)
        if tf and not fixed_segment_base(T, law_id, lc, a0, a1, ax, ay, aw, p, rk, m0, m1, m2,
                                         f0, f1, f2, lam, kx, ky, cb, sb):
            return ST_LOCAL_FAIL, j0
        thb[k] = tb
        for i in range(a0, a1):
            an[i] = ax[i] * cb + ay[i] * sb
        _rot_bend(rk, cb, sb, rkb)
        th, xp, zp = 0.0, 0.0, 0.0
        pv = (lam, kap, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for j in range(j0, seg_st[k + 1]):
            hj = h[j]
            fs0 = alpha * fa[j, 0] + fv0
            fs1 = alpha * fa[j, 1] + fv1
            fs2 = alpha * fa[j, 2] + fv2
            ok, pv, d1t, d1x, d1z, d1m0, d1m1, d1m2, nax = _stage(
                law_id, lc, lo, hi, a0, a1, an, ay, p, aw, amax, rkb, th, m0, m1, m2,
                fs0, fs1, fs2, pv)
            if ok and tg:
                t0, t2 = _dir(rkb, th)
                planar_record(T, j, t0, t2)
                ok = planar_rhs(law_id, lc, a0, a1, an, p, aw, pv, t0, t2, fs0, fs2, m1, T, 0.0,
                                T.K[0], T.K[0])
            if ok and tf:
                fixed_record(T, j, rkb, cb, sb, th, xp, zp, scr)
                ok = fixed_rhs(law_id, lc, a0, a1, an, ax, ay, cb, sb, p, aw, pv, rkb, th, m0, m1,
                               m2, fs0, fs1, fs2, T, 0.0, T.K[0], T.K[0])
            if not ok:
                return ST_LOCAL_FAIL, j
            _record(j, rkb, cb, sb, pk, th, xp, zp, pv[0], pv[1], m0, m1, m2, nax, pos, rot,
                    lam_o, kap_o, mom, nax_o)
            fs0 = alpha * fm[j, 0] + fv0
            fs1 = alpha * fm[j, 1] + fv1
            fs2 = alpha * fm[j, 2] + fv2
            hh = 0.5 * hj
            ok, p2, d2t, d2x, d2z, d2m0, d2m1, d2m2, _n = _stage(
                law_id, lc, lo, hi, a0, a1, an, ay, p, aw, amax, rkb, th + hh * d1t,
                m0 + hh * d1m0, m1 + hh * d1m1, m2 + hh * d1m2, fs0, fs1, fs2, pv)
            if ok and tg:
                ok = _tstage(T, law_id, lc, a0, a1, an, p, aw, rkb, th + hh * d1t, p2, fs0, fs2,
                             m1 + hh * d1m1, hh, 0, 1)
            if ok and tf:
                ok = fixed_rhs(law_id, lc, a0, a1, an, ax, ay, cb, sb, p, aw, p2, rkb,
                               th + hh * d1t, m0 + hh * d1m0, m1 + hh * d1m1, m2 + hh * d1m2,
                               fs0, fs1, fs2, T, hh, T.K[0], T.K[1])
            if not ok:
                return ST_LOCAL_FAIL, j
            ok, p3, d3t, d3x, d3z, d3m0, d3m1, d3m2, _n = _stage(
                law_id, lc, lo, hi, a0, a1, an, ay, p, aw, amax, rkb, th + hh * d2t,
                m0 + hh * d2m0, m1 + hh * d2m1, m2 + hh * d2m2, fs0, fs1, fs2, p2)
            if ok and tg:
                ok = _tstage(T, law_id, lc, a0, a1, an, p, aw, rkb, th + hh * d2t, p3, fs0, fs2,
                             m1 + hh * d2m1, hh, 1, 2)
            if ok and tf:
                ok = fixed_rhs(law_id, lc, a0, a1, an, ax, ay, cb, sb, p, aw, p3, rkb,
                               th + hh * d2t, m0 + hh * d2m0, m1 + hh * d2m1, m2 + hh * d2m2,
                               fs0, fs1, fs2, T, hh, T.K[1], T.K[2])
            if not ok:
                return ST_LOCAL_FAIL, j
            fs0 = alpha * fb[j, 0] + fv0
            fs1 = alpha * fb[j, 1] + fv1
            fs2 = alpha * fb[j, 2] + fv2
            ok, pv, d4t, d4x, d4z, d4m0, d4m1, d4m2, _n = _stage(
                law_id, lc, lo, hi, a0, a1, an, ay, p, aw, amax, rkb, th + hj * d3t,
                m0 + hj * d3m0, m1 + hj * d3m1, m2 + hj * d3m2, fs0, fs1, fs2, p3)
            if ok and tg:
                ok = _tstage(T, law_id, lc, a0, a1, an, p, aw, rkb, th + hj * d3t, pv, fs0, fs2,
                             m1 + hj * d3m1, hj, 2, 3)
            if ok and tf:
                ok = fixed_rhs(law_id, lc, a0, a1, an, ax, ay, cb, sb, p, aw, pv, rkb,
                               th + hj * d3t, m0 + hj * d3m0, m1 + hj * d3m1, m2 + hj * d3m2,
                               fs0, fs1, fs2, T, hj, T.K[2], T.K[3])
            if not ok:
                return ST_LOCAL_FAIL, j
            s6 = hj / 6.0
            th += s6 * (d1t + 2.0 * d2t + 2.0 * d3t + d4t)
            xp += s6 * (d1x + 2.0 * d2x + 2.0 * d3x + d4x)
            zp += s6 * (d1z + 2.0 * d2z + 2.0 * d3z + d4z)
            m0 += s6 * (d1m0 + 2.0 * d2m0 + 2.0 * d3m0 + d4m0)
            m1 += s6 * (d1m1 + 2.0 * d2m1 + 2.0 * d3m1 + d4m1)
            m2 += s6 * (d1m2 + 2.0 * d2m2 + 2.0 * d3m2 + d4m2)
            if tg:
                planar_rk_step(T, hj)
            if tf:
                rk_step(T, hj, NF)
        lam, kap = pv[0], pv[1]
        if k == n_seg - 1:
            jt = seg_st[n_seg]
            fs0 = alpha * fb[jt - 1, 0] + fv0
            fs1 = alpha * fb[jt - 1, 1] + fv1
            fs2 = alpha * fb[jt - 1, 2] + fv2
            ok, pv, _a, _b, _c, _d, _e, _f, nax = _stage(
                law_id, lc, lo, hi, a0, a1, an, ay, p, aw, amax, rkb, th, m0, m1, m2,
                fs0, fs1, fs2, pv)
            if not ok:
                return ST_LOCAL_FAIL, jt
            _record(jt, rkb, cb, sb, pk, th, xp, zp, pv[0], pv[1], m0, m1, m2, nax, pos, rot,
                    lam_o, kap_o, mom, nax_o)
            if tg:
                t0, t2 = _dir(rkb, th)
                planar_record(T, jt, t0, t2)
            if tf:
                fixed_record(T, jt, rkb, cb, sb, th, xp, zp, scr)
        # Next segment's base frame and origin.
        if tf:
            fixed_segment_end(T, rkb, cb, sb, th, xp, zp, scr)
        _section_frame(rkb, cb, sb, th, tmp)
        for i in range(3):
            pk[i] = pk[i] + rkb[i, 0] * xp + rkb[i, 2] * zp
        rk, tmp = tmp, rk
    _residual(n_m, n_f, rk, pk, m0, m1, m2, fv0, fv1, fv2, alpha, A.qm, A.qm_loc, A.f_loc,
              A.cab_t, A.cab_a, res)
    if tg:
        planar_residual(n_f, rk[0, 2], rk[2, 2], pk[0], pk[2], alpha, A.f_loc, A.cab_t,
                        A.cab_a, T)
    if tf:
        fixed_residual(n_f, rk, pk, m0, m1, m2, alpha, A.qm, A.qm_loc, A.f_loc, A.cab_t,
                       A.cab_a, T)
    for i in range(len(res)):
        if not math.isfinite(res[i]):
            return ST_NONFINITE, -1
    return ST_OK, -1


@njit
def unit(dx, dy, dz):
    """(dx, dy, dz) / |(dx, dy, dz)|, scaled first so that no square overflows (a cable
    anchored 1e300 m away still pulls); (0, 0, 0) for the zero vector."""
    m = max(abs(dx), abs(dy), abs(dz))
    if m == 0.0 or not math.isfinite(m):
        return 0.0, 0.0, 0.0
    dx, dy, dz = dx / m, dy / m, dz / m
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    return dx / n, dy / n, dz / n


@njit
def _residual(n_m, n_f, rt, pt, m0, m1, m2, fv0, fv1, fv2, alpha, qm, qm_loc, f_loc,
              cab_t, cab_a, res):
    """Shooting residual: tip moment mismatch, then shape-dependent tip force mismatch."""
    d0, d1, d2 = tip_moment_mismatch(m0, m1, m2, alpha, qm, qm_loc, rt)
    if n_m == 1:
        res[0] = d1
    else:
        res[0] = d0 * rt[0, 0] + d1 * rt[1, 0] + d2 * rt[2, 0]
        res[1] = d0 * rt[0, 1] + d1 * rt[1, 1] + d2 * rt[2, 1]
    if n_f == 0:
        return
    ft0 = alpha * (rt[0, 0] * f_loc[0] + rt[0, 1] * f_loc[1] + rt[0, 2] * f_loc[2])
    ft1 = alpha * (rt[1, 0] * f_loc[0] + rt[1, 1] * f_loc[1] + rt[1, 2] * f_loc[2])
    ft2 = alpha * (rt[2, 0] * f_loc[0] + rt[2, 1] * f_loc[1] + rt[2, 2] * f_loc[2])
    for c in range(len(cab_t)):
        ux, uy, uz = unit(cab_a[c, 0] - pt[0], cab_a[c, 1] - pt[1], cab_a[c, 2] - pt[2])
        ft0 += alpha * cab_t[c] * ux
        ft1 += alpha * cab_t[c] * uy
        ft2 += alpha * cab_t[c] * uz
    res[n_m] = fv0 - ft0
    if n_f == 2:
        res[n_m + 1] = fv2 - ft2
    else:
        res[n_m + 1] = fv1 - ft1
        res[n_m + 2] = fv2 - ft2
