# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The free-bend-plane kernel: the arm's full 3-D equilibrium (no single-plane assumption).

At every section the three cross-section equations (Eqs. 13-15) hold: with stretch ``lam``
and the curvature vector ``(kx, ky)`` in the cross-section frame, the actuator strains are
``e_i = lam - 1 - ax_i kx - ay_i ky`` (Eq. 7 with a'_in replaced by the offset along the
curvature), and

    sum F_i = F_d . e_z,   sum F_i ax_i = -M . e_y,   sum F_i ay_i = M . e_x

with ``F_d`` the resultant of the loads distal of ``s`` and ``M`` their moment about the
section (Eqs. 10-12).  The twisting component ``M . e_z`` is a reaction: the arm is rigid in
torsion and its frames are carried along without twist (Eq. 3 is torsion-free):

    p' = lam e_z,   e_x' = -kx e_z,   e_y' = -ky e_z,   e_z' = kx e_x + ky e_y,
    M' = -lam e_z x F_d.

The bend direction ``atan2(ky, kx)`` may turn along ``s``.  Shooting unknowns: the whole base
moment (3 components, base frame) and the shape-dependent tip force; residual: the whole
tip-moment mismatch (torque about the axis included) and the tip-force mismatch.
"""
import math

from .integrate_plane import ST_LOCAL_FAIL, ST_NONFINITE, ST_OK, section_solve, unit
from .jit import njit
from .layout import NY  # state: p, e_x, e_y, e_z, M (3 each), all in the base frame
from .tangent_common import rk_step
from .tangent_free import tangent_record, tangent_residual, tangent_rhs, tangent_start


@njit
def _free_rhs(law_id, lc, lo, hi, a0, a1, ax, ay, p, w, amax, y, f0, f1, f2, g, dy):
    """Derivative ``dy`` of the state ``y`` at a section with distal force ``f``.

    ``g`` (lam, kx, ky) is the starting guess of the section solve and receives its solution.
    Returns (ok, axial force N).
    """
    nax = f0 * y[9] + f1 * y[10] + f2 * y[11]
    mx = y[12] * y[3] + y[13] * y[4] + y[14] * y[5]
    my = y[12] * y[6] + y[13] * y[7] + y[14] * y[8]
    lam, kx, ky, ok, _i, _a, _b, _c, _e = section_solve(law_id, lc, lo, hi, a0, a1, ax, ay, p,
                                                        w, amax, 3, nax, -my, mx, g[0], g[1],
                                                        g[2])
    if not ok:
        lam, kx, ky, ok, _i, _a, _b, _c, _e = section_solve(law_id, lc, lo, hi, a0, a1, ax, ay,
                                                            p, w, amax, 3, nax, -my, mx, 1.0,
                                                            0.0, 0.0)
    if not ok:
        return False, nax
    g[0], g[1], g[2] = lam, kx, ky
    for i in range(3):
        ez = y[9 + i]
        dy[i] = lam * ez
        dy[3 + i] = -kx * ez
        dy[6 + i] = -ky * ez
        dy[9 + i] = kx * y[3 + i] + ky * y[6 + i]
    dy[12] = -lam * (y[10] * f2 - y[11] * f1)
    dy[13] = -lam * (y[11] * f0 - y[9] * f2)
    dy[14] = -lam * (y[9] * f1 - y[10] * f0)
    return True, nax


@njit
def _rk_stage(law_id, lc, lo, hi, a0, a1, ax, ay, p, w, amax, y, k_in, c, yt, f, g, k_out,
              T, stage):
    """One RK4 stage: ``k_out`` at ``yt = y + c k_in`` (section guess ``g``, in place), and
    its tangents ``T.K[stage]`` when sensitivities are asked for."""
    for i in range(NY):
        yt[i] = y[i] + c * k_in[i]
    ok, _n = _free_rhs(law_id, lc, lo, hi, a0, a1, ax, ay, p, w, amax, yt, f[0], f[1], f[2],
                       g, k_out)
    if ok and T.nd > 0:
        ok = tangent_rhs(law_id, lc, a0, a1, ax, ay, p, w, yt, f, g, T, c,
                         T.K[stage - 1], T.K[stage])
    return ok


@njit
def _orthonormalize(y):
    """Project the frame back onto SO(3) (RK4 leaves an O(h^5) drift): e_z first."""
    n = math.sqrt(y[9] * y[9] + y[10] * y[10] + y[11] * y[11])
    for i in range(9, 12):
        y[i] /= n
    d = y[3] * y[9] + y[4] * y[10] + y[5] * y[11]
    for i in range(3):
        y[3 + i] -= d * y[9 + i]
    n = math.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5])
    for i in range(3, 6):
        y[i] /= n
    y[6] = y[10] * y[5] - y[11] * y[4]
    y[7] = y[11] * y[3] - y[9] * y[5]
    y[8] = y[9] * y[4] - y[10] * y[3]


@njit
def _record_free(j, y, g, nax, pos, rot, lam_o, kap_o, curv, mom, nax_o):
    for i in range(3):
        pos[j, i] = y[i]
        rot[j, i, 0] = y[3 + i]
        rot[j, i, 1] = y[6 + i]
        rot[j, i, 2] = y[9 + i]
        mom[j, i] = y[12 + i]
    lam_o[j] = g[0]
    kap_o[j] = math.hypot(g[1], g[2])
    curv[j, 0], curv[j, 1] = g[1], g[2]
    nax_o[j] = nax


@njit
def _force_at(fl, j, alpha, fv, out):
    for i in range(3):
        out[i] = alpha * fl[j, i] + fv[i]


@njit
def integrate_free(u, A, O, res):
    """Integrate the arm from the base for shooting unknowns ``u`` (free bend plane).

    ``u`` = (M_x, M_y, M_z) at the base [N m] and, for ``n_f = 3``, the tip force [N];
    ``A`` a :class:`~.layout.ShootIn`, ``O`` a :class:`~.layout.NodeOut`.  Fills the node
    outputs and ``res``; with ``A.tg.nd > 0`` also the state tangents at every node and the
    residual's tangents (``tangent_free``).  Returns (status, failed node or -1).
    """
    T = A.tg
    n_f, law_id, lc, lo, hi, alpha = A.n_f, A.law_id, A.lc, A.lo, A.hi, A.alpha
    seg_a, ax, ay, aw, amaxs, p, seg_st, h = (A.seg_a, A.ax, A.ay, A.aw, A.amaxs, A.p,
                                              A.seg_st, A.h)
    fa, fm, fb = A.fa, A.fm, A.fb
    pos, rot, lam_o, kap_o, curv, mom, nax_o, thb = (O.pos, O.rot, O.lam, O.kap, O.curv,
                                                     O.mom, O.nax, O.thb)
    S = A.scr                 # the state, its stages and scratch: no arrays created here
    y, yt = S[0:NY], S[NY:2 * NY]
    k1, k2, k3, k4 = S[2 * NY:3 * NY], S[3 * NY:4 * NY], S[4 * NY:5 * NY], S[5 * NY:6 * NY]
    o = 6 * NY
    fv, f, g = S[o:o + 3], S[o + 3:o + 6], S[o + 6:o + 9]
    gs, g1 = S[o + 9:o + 12], S[o + 12:o + 15]
    gm = S[o + 15:o + 18]     # section state at the previous step's midpoint
    for i in range(3):
        fv[i] = u[3 + i] if n_f == 3 else 0.0
    for i in range(NY):
        y[i] = 0.0
    y[3], y[7], y[11] = 1.0, 1.0, 1.0
    y[12], y[13], y[14] = u[0], u[1], u[2]
    if T.nd > 0:
        tangent_start(T)
    g[0], g[1], g[2] = 1.0, 0.0, 0.0
    have_mid = False
    n_seg = len(seg_a) - 1
    for k in range(n_seg):
        a0, a1, amax = seg_a[k], seg_a[k + 1], amaxs[k]
        have_mid = False      # the section state jumps at a segment boundary
        for j in range(seg_st[k], seg_st[k + 1]):
            hj = h[j]
            _force_at(fa, j, alpha, fv, f)
            ok, nax = _free_rhs(law_id, lc, lo, hi, a0, a1, ax, ay, p, aw, amax, y, f[0], f[1],
                                f[2], g, k1)
            if ok and T.nd > 0:
                tangent_record(T, j)
                ok = tangent_rhs(law_id, lc, a0, a1, ax, ay, p, aw, y, f, g, T, 0.0,
                                 T.K[0], T.K[0])
            if not ok:
                return ST_LOCAL_FAIL, j
            _record_free(j, y, g, nax, pos, rot, lam_o, kap_o, curv, mom, nax_o)
            if j == seg_st[k]:
                thb[k] = math.atan2(g[2], g[1]) if math.hypot(g[1], g[2]) > 1e-12 else 0.0
            # Section guesses extrapolated linearly in s (h/2 apart): the Newton solves
            # start within O(h^2) of their answer.
            for i in range(3):
                g1[i] = g[i]
                gs[i] = 2.0 * g[i] - gm[i] if have_mid else g[i]
            _force_at(fm, j, alpha, fv, f)
            if not (_rk_stage(law_id, lc, lo, hi, a0, a1, ax, ay, p, aw, amax, y, k1,
                              0.5 * hj, yt, f, gs, k2, T, 1)
                    and _rk_stage(law_id, lc, lo, hi, a0, a1, ax, ay, p, aw, amax, y, k2,
                                  0.5 * hj, yt, f, gs, k3, T, 2)):
                return ST_LOCAL_FAIL, j
            for i in range(3):
                gm[i] = gs[i]
                gs[i] = 2.0 * gs[i] - g1[i]
            have_mid = True
            _force_at(fb, j, alpha, fv, f)
            if not _rk_stage(law_id, lc, lo, hi, a0, a1, ax, ay, p, aw, amax, y, k3, hj, yt,
                             f, gs, k4, T, 3):
                return ST_LOCAL_FAIL, j
            s6 = hj / 6.0
            for i in range(NY):
                y[i] += s6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            if T.nd > 0:
                rk_step(T, hj, NY)
            _orthonormalize(y)
            for i in range(3):
                g[i] = gs[i]
        if k == n_seg - 1:
            jt = seg_st[n_seg]
            _force_at(fb, jt - 1, alpha, fv, f)
            ok, nax = _free_rhs(law_id, lc, lo, hi, a0, a1, ax, ay, p, aw, amax, y, f[0], f[1],
                                f[2], g, k1)
            if not ok:
                return ST_LOCAL_FAIL, jt
            _record_free(jt, y, g, nax, pos, rot, lam_o, kap_o, curv, mom, nax_o)
            if T.nd > 0:
                tangent_record(T, jt)
    _residual_free(n_f, y, fv, alpha, A.qm, A.qm_loc, A.f_loc, A.cab_t, A.cab_a, res)
    if T.nd > 0:
        tangent_residual(n_f, y, alpha, A.qm_loc, A.f_loc, A.cab_t, A.cab_a, T)
    for i in range(len(res)):
        if not math.isfinite(res[i]):
            return ST_NONFINITE, -1
    return ST_OK, -1


@njit
def _residual_free(n_f, y, fv, alpha, qm, qm_loc, f_loc, cab_t, cab_a, res):
    """Whole tip-moment mismatch (base frame), then the shape-dependent tip-force mismatch."""
    for i in range(3):
        res[i] = y[12 + i] - alpha * (qm[i] + y[3 + i] * qm_loc[0] + y[6 + i] * qm_loc[1]
                                      + y[9 + i] * qm_loc[2])
    if n_f == 0:
        return
    ft0 = alpha * (y[3] * f_loc[0] + y[6] * f_loc[1] + y[9] * f_loc[2])
    ft1 = alpha * (y[4] * f_loc[0] + y[7] * f_loc[1] + y[10] * f_loc[2])
    ft2 = alpha * (y[5] * f_loc[0] + y[8] * f_loc[1] + y[11] * f_loc[2])
    for c in range(len(cab_t)):
        ux, uy, uz = unit(cab_a[c, 0] - y[0], cab_a[c, 1] - y[1], cab_a[c, 2] - y[2])
        ft0 += alpha * cab_t[c] * ux
        ft1 += alpha * cab_t[c] * uy
        ft2 += alpha * cab_t[c] * uz
    res[3] = fv[0] - ft0
    res[4] = fv[1] - ft1
    res[5] = fv[2] - ft2
