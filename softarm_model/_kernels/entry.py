# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The packed entry point: one cheap dispatch from Python into the kernels.

Input layouts are built by ``compile.pack``; the output layout is :data:`.layout.OUT_FIELDS`
(sliced with the offsets ``OFF``).
"""
import math

import numpy as np

from .integrate_plane import ST_OK, actuator_pass
from .jit import njit
from .law import (  # noqa: F401 - the law evaluations Python asks for
    evaluate_many,
    free_contraction_strain,
    linear_eval,
    mckibben_eval,
    poly_c,
    poly_fc,
)
from .layout import (
    F_BPR,
    F_CURV,
    F_FORCE,
    F_KAP,
    F_LAM,
    F_MOM,
    F_NAX,
    F_POS,
    F_ROT,
    F_STATS,
    F_STRAIN,
    F_THB,
    NS,
    NY,
    SCRATCH,
    SH_CONVERGED,
    SH_LOCAL_FAIL,
    ArmIn,
    LoadIn,
    NodeOut,
    ShootIn,
    Tangent,
)
from .maslov import maslov_index  # noqa: F401 - the stability index's entry
from .newton import evaluate_once, shoot
from .unloaded import closed_form_sections, constant_curvature

MODE_SHOOT_FIXED = 0
MODE_CONSTANT_CURVATURE = 1
MODE_CLOSED_FORM = 2
MODE_SHOOT_FREE = 3
#: Flags added to a shooting mode.  ``MODE_FINISH_PLAIN``: a cold start in 3-D drops its
#: variational equations once the residual is below ``newton.EXACT_UNTIL`` (a direct cold
#: solve; not a continuation step, whose Jacobian the next step starts from).
#: ``MODE_COLD_START``: the shooting starts from the unloaded shape's cold guess, computed
#: here (:func:`constant_curvature` with the section guesses in ``guess``, then
#: :func:`cold_guess`), in the same call; where the unloaded shape fails it returns
#: ``SH_LOCAL_FAIL`` with no evaluation (``u`` zero).
#: ``MODE_EXACT_FIRST``: a start with a Jacobian takes the exact one at its first
#: evaluation instead (``newton.shoot``).
MODE_FINISH_PLAIN = 8
MODE_COLD_START = 16
MODE_EXACT_FIRST = 32
#: ``MODE_EVALUATE``: one integration at ``u``, no iteration: the scaled residual
#: ``r * rscale`` into ``guess[0]``, and with the tangent ``TGH``/``TGB`` carrying the
#: unknowns the scaled exact Jacobian into ``J`` (a Python-side corrector's evaluation).
MODE_EVALUATE = 64
#: ``MODE_CONTRACT``: Newton from a predictor that must reach (``newton.shoot``'s
#: ``contract``: the direct step of a cold solve).
MODE_CONTRACT = 128
#: ``MODE_FULL_STEPS`` (with ``MODE_CONTRACT``): no damped step (a warm step).
MODE_FULL_STEPS = 256


@njit
def _stats(strain, dom_lo, dom_hi, bpr, stats):
    """stats <- (min strain, max strain, strains outside [dom_lo, dom_hi], max |bpr|)."""
    lo, hi, n_out, b = math.inf, -math.inf, 0, 0.0
    for j in range(strain.shape[0]):
        b = max(b, abs(bpr[j]))
        for i in range(strain.shape[1]):
            e = strain[j, i]
            if math.isfinite(e):
                lo, hi = min(lo, e), max(hi, e)
                if e < dom_lo or e > dom_hi:
                    n_out += 1
    stats[0], stats[1], stats[2], stats[3] = lo, hi, n_out, b


@njit(allocates=True)
def unpack_tangent(H, B):
    """The :class:`~.layout.Tangent` of a :class:`~.layout.PackedTangent` (header ``H``,
    buffer ``B``; the layout of ``layout.tangent_shapes``)."""
    nd, n_u, n_g, n_n, n_res, n_in = H[0], H[1], H[2], H[3], H[4], H[5]
    o = 0
    Y0 = B[o:o + NY * nd].reshape((NY, nd))
    o += NY * nd
    dP = B[o:o + n_g * nd].reshape((n_g, nd))
    o += n_g * nd
    dF = B[o:o + 3 * nd].reshape((3, nd))
    o += 3 * nd
    dFV = B[o:o + 3 * nd].reshape((3, nd))
    o += 3 * nd
    Y = B[o:o + NY * nd].reshape((NY, nd))
    o += NY * nd
    Yt = B[o:o + NY * nd].reshape((NY, nd))
    o += NY * nd
    K = B[o:o + 4 * NY * nd].reshape((4, NY, nd))
    o += 4 * NY * nd
    node = B[o:o + n_n * NY * nd].reshape((n_n, NY, nd))
    o += n_n * NY * nd
    dres = B[o:o + n_res * nd].reshape((n_res, nd))
    o += n_res * nd
    dfp = B[o:o + n_g]
    o += n_g
    S = B[o:o + NS * nd].reshape((NS, nd))
    return Tangent(nd, n_u, n_in, Y0, dP, dF, dFV, Y, Yt, K, node, dres, dfp, S)


@njit(allocates=True, inline=True)
def unpack_arm(I, G):
    """The arm blocks ``I`` (:data:`.layout.INT_FIELDS`) and ``G``
    (:data:`.layout.GEOMETRY_FIELDS`) as an :class:`~.layout.ArmIn` of views."""
    n_seg, n_g, n_st, n_a, n_lc = I[2], I[3], I[4], I[5], I[6]
    o = 7
    seg_a = I[o:o + n_seg + 1]
    o += n_seg + 1
    seg_st = I[o:o + n_seg + 1]
    o += n_seg + 1
    seg_f = I[o:o + n_seg + 1]
    o += n_seg + 1
    g_ch = I[o:o + n_g]
    o += n_g
    a_ch = I[o:o + n_a]
    o = 4
    lc = G[o:o + n_lc]
    o += n_lc
    ax = G[o:o + n_g]
    ay = G[o + n_g:o + 2 * n_g]
    aw = G[o + 2 * n_g:o + 3 * n_g]
    o += 3 * n_g
    amaxs = G[o:o + n_seg]
    o += n_seg
    h = G[o:o + n_st]
    o += n_st
    fx = G[o:o + n_a]
    fy = G[o + n_a:o + 2 * n_a]
    return ArmIn(I[0], I[1] == 1, n_seg, n_g, n_st, n_a, n_lc, seg_a, seg_st, seg_f, g_ch,
                 a_ch, G[0], G[1], G[2], G[3], lc, ax, ay, aw, amaxs, h, fx, fy)


@njit(allocates=True, inline=True)
def unpack_loads(LI, LF, n_st):
    """One load case ``LI`` (:data:`.layout.LOAD_INT_FIELDS`), ``LF``
    (:data:`.layout.LOAD_FIELDS`) on ``n_st`` steps, as a :class:`~.layout.LoadIn`."""
    n_f, n_cab = LI[0], LI[1]
    fa = LF[0:3 * n_st].reshape((n_st, 3))
    fm = LF[3 * n_st:6 * n_st].reshape((n_st, 3))
    fb = LF[6 * n_st:9 * n_st].reshape((n_st, 3))
    o = 9 * n_st
    qm = LF[o:o + 3]
    qm_loc = LF[o + 3:o + 6]
    f_loc = LF[o + 6:o + 9]
    o += 9
    cab_t = LF[o:o + n_cab]
    cab_a = LF[o + n_cab:o + 4 * n_cab].reshape((n_cab, 3))
    return LoadIn(n_f, n_cab, fa, fm, fb, qm, qm_loc, f_loc, cab_t, cab_a)


@njit(allocates=True)
def solve_packed(mode, u, J, have_j, uscale, rscale, tol, max_iter, alpha, pch, I, G, LI, LF,
                 OFF, OUT, REG, guess, TGH, TGB, TGNH, TGNB):
    """Single entry point over packed arrays.

    ``mode``: :data:`MODE_SHOOT_FIXED` / :data:`MODE_SHOOT_FREE` (``u``, ``J`` updated in
    place), :data:`MODE_CONSTANT_CURVATURE`, or :data:`MODE_CLOSED_FORM` (then constant
    curvature).  ``TGH``, ``TGB``: a :class:`~.layout.PackedTangent` (header, buffer); with
    ``nd > 0`` every evaluation integrates the variational equations alongside (exact
    Newton steps, and the sensitivities of the final state in its ``node`` / ``dres``).
    ``TGNH``, ``TGNB``: the unknowns' tangents alone, for fresh Jacobians (``nd = 0``:
    finite differences).
    Returns (status, iterations, evaluations, residual norm, failed node).
    """
    (law_id, spatial, n_seg, n_g, n_st, n_a, _n_lc, seg_a, seg_st, seg_f, g_ch, a_ch, lo, hi,
     dom_lo, dom_hi, lc, ax, ay, aw, amaxs, h, fx, fy) = unpack_arm(I, G)
    p = np.empty(n_g)
    for i in range(n_g):
        p[i] = pch[g_ch[i]]
    fp = np.empty(n_a)
    for i in range(n_a):
        fp[i] = pch[a_ch[i]]
    n = n_st + 1
    pos = OUT[OFF[F_POS]:OFF[F_POS + 1]].reshape((n, 3))
    rot = OUT[OFF[F_ROT]:OFF[F_ROT + 1]].reshape((n, 3, 3))
    lam_o = OUT[OFF[F_LAM]:OFF[F_LAM + 1]]
    kap_o = OUT[OFF[F_KAP]:OFF[F_KAP + 1]]
    nax_o = OUT[OFF[F_NAX]:OFF[F_NAX + 1]]
    bpr = OUT[OFF[F_BPR]:OFF[F_BPR + 1]]
    mom = OUT[OFF[F_MOM]:OFF[F_MOM + 1]].reshape((n, 3))
    curv = OUT[OFF[F_CURV]:OFF[F_CURV + 1]].reshape((n, 2))
    thb = OUT[OFF[F_THB]:OFF[F_THB + 1]]
    strain = OUT[OFF[F_STRAIN]:OFF[F_STRAIN + 1]].reshape((n, n_a))
    force = OUT[OFF[F_FORCE]:OFF[F_FORCE + 1]].reshape((n, n_a))
    stats = OUT[OFF[F_STATS]:OFF[F_STATS + 1]]
    region = REG.reshape((n, n_a))
    finish_plain = (mode & MODE_FINISH_PLAIN) != 0
    cold = (mode & MODE_COLD_START) != 0
    exact_first = (mode & MODE_EXACT_FIRST) != 0
    evaluate = (mode & MODE_EVALUATE) != 0
    contract = (mode & MODE_CONTRACT) != 0
    full_steps = (mode & MODE_FULL_STEPS) != 0
    mode = mode & 7
    free = mode == MODE_SHOOT_FREE
    if mode == MODE_CLOSED_FORM and not closed_form_sections(law_id, lc, lo, hi, seg_a, ax, ay,
                                                             p, spatial, guess):
        return SH_LOCAL_FAIL, 0, 0, 0.0, 0
    if mode == MODE_CONSTANT_CURVATURE or mode == MODE_CLOSED_FORM:
        st, node = constant_curvature(law_id, lc, lo, hi, seg_a, ax, ay, aw, amaxs, p, seg_st,
                                      h, spatial, pos, rot, lam_o, kap_o, mom, nax_o, thb, guess)
        actuator_pass(law_id, lc, False, seg_f, seg_st, thb, fx, fy, fp, rot, lam_o, kap_o,
                      curv, mom, strain, force, region, bpr)
        _stats(strain, dom_lo, dom_hi, bpr, stats)
        return (SH_CONVERGED if st == ST_OK else SH_LOCAL_FAIL), 0, 1, 0.0, node
    n_m = 3 if free else (2 if spatial else 1)
    n_f, _n_cab, fa, fm, fb, qm, qm_loc, f_loc, cab_t, cab_a = unpack_loads(LI, LF, n_st)
    scr = np.empty(SCRATCH)     # shared: the two records never integrate at once
    A = ShootIn(n_m, n_f, free, law_id, lc, lo, hi, seg_a, ax, ay, aw, amaxs, p, seg_st, h,
                fa, fm, fb, alpha, qm, qm_loc, f_loc, cab_t, cab_a, spatial, np.empty(n_g),
                unpack_tangent(TGH, TGB), scr)
    O = NodeOut(pos, rot, lam_o, kap_o, curv, mom, nax_o, thb)
    An = ShootIn(n_m, n_f, free, law_id, lc, lo, hi, seg_a, ax, ay, aw, amaxs, p, seg_st, h,
                 fa, fm, fb, alpha, qm, qm_loc, f_loc, cab_t, cab_a, spatial, A.an,
                 unpack_tangent(TGNH, TGNB), scr)
    if cold:
        if guess.shape[0] < n_seg or guess.shape[1] < 3:
            raise ValueError('a cold start needs one section guess (lam, k1, k2) per segment')
        for i in range(len(u)):
            u[i] = 0.0
        st, node = constant_curvature(law_id, lc, lo, hi, seg_a, ax, ay, aw, amaxs, p, seg_st,
                                      h, spatial, pos, rot, lam_o, kap_o, mom, nax_o, thb,
                                      guess)
        if st != ST_OK:             # no unloaded shape to start from: no evaluation made
            return SH_LOCAL_FAIL, 0, 0, math.inf, node
        cold_guess(n_m, I, LI, LF, OFF, OUT, u)
    if evaluate:
        res = evaluate_once(u, J, uscale, rscale, A, O, guess)
    else:
        res = shoot(u, J, have_j, uscale, rscale, tol, max_iter, A, O, An, finish_plain,
                    exact_first, contract, full_steps)
    actuator_pass(law_id, lc, free, seg_f, seg_st, thb, fx, fy, fp, rot, lam_o, kap_o, curv,
                  mom, strain, force, region, bpr)
    _stats(strain, dom_lo, dom_hi, bpr, stats)
    return res


@njit(allocates=True)
def cold_guess(n_m, I, LI, LF, OFF, OUT, u):
    """``u`` <- a cold start's shooting unknowns: the moment about the base [N m] of the
    loads acting on the shape in ``OUT`` (the unloaded one), and the shape-dependent tip
    force [N] there (follower force and cable pulls, Eq. 12).

    The moment of the fixed loads is sum_j (r_j+1 - r_j) x F_d,j (the distal force at each
    step's midpoint, ``LF``'s ``fm``): exactly sum_i r_i x f_i for forces at the nodes
    (Abel summation, r(0) = 0), the midpoint rule for the distributed weight.
    """
    n_st = I[4]
    n = n_st + 1
    pos = OUT[OFF[F_POS]:OFF[F_POS + 1]].reshape((n, 3))
    rt = OUT[OFF[F_ROT]:OFF[F_ROT + 1]].reshape((n, 3, 3))[n - 1]
    n_f, n_cab, _fa, fm, _fb, qm, qm_loc, f_loc, cab_t, cab_a = unpack_loads(LI, LF, n_st)
    ft = np.zeros(3)
    m = np.zeros(3)
    for i in range(3):
        m[i] = qm[i]
        for j in range(3):
            m[i] += rt[i, j] * qm_loc[j]
            ft[i] += rt[i, j] * f_loc[j]
    tip = pos[n - 1]
    for c in range(n_cab):
        d0, d1, d2 = cab_a[c, 0] - tip[0], cab_a[c, 1] - tip[1], cab_a[c, 2] - tip[2]
        big = max(abs(d0), abs(d1), abs(d2))     # scaled first: no overflow for far anchors
        if big > 0.0:
            d0, d1, d2 = d0 / big, d1 / big, d2 / big
            ln = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            ft[0] += cab_t[c] * d0 / ln
            ft[1] += cab_t[c] * d1 / ln
            ft[2] += cab_t[c] * d2 / ln
    for j in range(n_st):
        d0 = pos[j + 1, 0] - pos[j, 0]
        d1 = pos[j + 1, 1] - pos[j, 1]
        d2 = pos[j + 1, 2] - pos[j, 2]
        f0, f1, f2 = fm[j, 0] + ft[0], fm[j, 1] + ft[1], fm[j, 2] + ft[2]
        m[0] += d1 * f2 - d2 * f1
        m[1] += d2 * f0 - d0 * f2
        m[2] += d0 * f1 - d1 * f0
    if n_m == 1:
        u[0] = m[1]
    else:
        for i in range(n_m):
            u[i] = m[i]
    if n_f == 2:
        u[n_m], u[n_m + 1] = ft[0], ft[2]
    elif n_f == 3:
        u[n_m], u[n_m + 1], u[n_m + 2] = ft[0], ft[1], ft[2]


def solve_packed_for(kernel):
    """``solve_packed`` re-bound to a user law's scalar kernel (:mod:`.custom`)."""
    from .custom import solve_packed_for as rebind
    return rebind(kernel)
