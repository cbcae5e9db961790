# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Shooting driver (Newton with a finite-difference Jacobian, Broyden updates, backtracking)
and the constant-curvature kernel for unloaded arms.

``A`` packs the integration inputs and ``O`` the output buffers, in the order of
``_kernels.integrate``'s arguments.
"""
import math

import numpy as np

from ._jit import njit
from ._kernels import (ST_LOCAL_FAIL, ST_OK, _record, _rot_bend, _section_frame,
                       actuator_pass, integrate, section_solve)
from ._law_kernels import free_contraction_strain

SH_CONVERGED = 0
SH_LOCAL_FAIL = 1       # no section equilibrium at the starting guess
SH_MAX_ITER = 2
SH_STALLED = 3          # no descent even with a fresh Jacobian
SH_NONFINITE = 4
SH_SINGULAR = 5
SH_REASONS = ('converged', 'no_section_equilibrium', 'iteration_limit', 'stalled',
              'non_finite', 'singular_jacobian')


@njit
def _run(u, A, O, res):
    return integrate(u, A[0], A[1], A[2], A[3], A[4], A[5], A[6], A[7], A[8], A[9], A[10],
                     A[11], A[12], A[13], A[14], A[15], A[16], A[17], A[18], A[19], A[20],
                     A[21], A[22], A[23], A[24], O[0], O[1], O[2], O[3], O[4], O[5], O[6], res)


@njit
def _norm(r, rscale):
    out = 0.0
    for i in range(len(r)):
        out = max(out, abs(r[i]) * rscale[i])
    return out


@njit
def _fd_jacobian(u, r, uscale, rscale, A, O, J):
    """Forward-difference Jacobian in scaled variables; returns (ok, evaluations)."""
    n = len(u)
    rp = np.empty(n)
    for j in range(n):
        hj = 1e-7 * max(abs(u[j]), uscale[j])
        up = u.copy()
        up[j] += hj
        st, _node = _run(up, A, O, rp)
        if st != ST_OK:
            up[j] = u[j] - hj
            st, _node = _run(up, A, O, rp)
            if st != ST_OK:
                return False, j + 1
            hj = -hj
        for i in range(n):
            J[i, j] = (rp[i] - r[i]) * rscale[i] * uscale[j] / hj
    return True, n


@njit
def shoot(u, J, have_j, uscale, rscale, tol, max_iter, A, O):
    """Drive the shooting residual to ``tol`` (scaled norm); ``u`` and ``J`` update in place.

    Returns (status, iterations, evaluations, residual norm, failed node).
    """
    n = len(u)
    r = np.empty(n)
    r_new = np.empty(n)
    st, node = _run(u, A, O, r)
    nfev = 1
    if st != ST_OK:
        return SH_LOCAL_FAIL if st == ST_LOCAL_FAIL else SH_NONFINITE, 0, nfev, math.inf, node
    norm = _norm(r, rscale)
    fresh = False
    if not have_j:
        ok, k = _fd_jacobian(u, r, uscale, rscale, A, O, J)
        nfev += k
        if not ok:
            return SH_LOCAL_FAIL, 0, nfev, norm, -1
        fresh = True
        if norm <= tol:
            # Converged at the guess: restore the outputs the Jacobian probes overwrote.
            _run(u, A, O, r)
            return SH_CONVERGED, 0, nfev + 1, norm, -1
    rh = np.empty(n)
    for it in range(max_iter):
        if norm <= tol:
            return SH_CONVERGED, it, nfev, norm, -1
        for i in range(n):
            rh[i] = r[i] * rscale[i]
        try:
            dh = np.linalg.solve(J, -rh)
        except Exception:  # noqa: B902 - numba raises a generic error for singular J
            dh = np.full(n, math.nan)
        good = True
        for i in range(n):
            if not math.isfinite(dh[i]):
                good = False
        t = 1.0
        accepted = False
        if good:
            for _ls in range(12):
                u_try = u + t * dh * uscale
                st, node = _run(u_try, A, O, r_new)
                nfev += 1
                if st == ST_OK:
                    nn = _norm(r_new, rscale)
                    if nn < (1.0 - 1e-4 * t) * norm or nn <= tol:
                        accepted = True
                        break
                t *= 0.5
        if not accepted:
            if fresh:
                return SH_STALLED if good else SH_SINGULAR, it, nfev, norm, node
            ok, k = _fd_jacobian(u, r, uscale, rscale, A, O, J)
            nfev += k
            if not ok:
                return SH_LOCAL_FAIL, it, nfev, norm, -1
            fresh = True
            continue
        # Broyden's good update in scaled variables.
        sh = t * dh
        ss = 0.0
        for i in range(n):
            ss += sh[i] * sh[i]
        if ss > 0.0:
            y = np.empty(n)
            for i in range(n):
                y[i] = (r_new[i] - r[i]) * rscale[i]
            corr = y - J @ sh
            for i in range(n):
                for j in range(n):
                    J[i, j] += corr[i] * sh[j] / ss
        u[:] = u_try
        r[:] = r_new
        norm = nn
        fresh = False
    if norm <= tol:
        return SH_CONVERGED, max_iter, nfev, norm, -1
    return SH_MAX_ITER, max_iter, nfev, norm, -1


@njit
def constant_curvature(law_id, lc, lo, hi, seg_a, ax, ay, aw, amaxs, p, seg_st, h, spatial,
                       pos, rot, lam_o, kap_o, mom, nax_o, thb, guess):
    """Unloaded arm: one section solve per segment, exact arcs between nodes (Sec. 3.3).

    ``guess`` (n_seg, 3) holds (lam, k1, k2) starting values and receives the solutions.
    Returns (status, failed node).
    """
    rk = np.eye(3)
    pk = np.zeros(3)
    n_seg = len(seg_a) - 1
    for k in range(n_seg):
        a0, a1, amax = seg_a[k], seg_a[k + 1], amaxs[k]
        j0, j1 = seg_st[k], seg_st[k + 1]
        n_v = 3 if spatial else 2
        lam, k1, k2, ok, _it, _a, _b, _c = section_solve(law_id, lc, lo, hi, a0, a1, ax, ay, p, aw,
                                                         amax,
                                             n_v, 0.0, 0.0, 0.0, guess[k, 0], guess[k, 1],
                                             guess[k, 2] if spatial else 0.0)
        if not ok:
            return ST_LOCAL_FAIL, j0
        guess[k, 0], guess[k, 1], guess[k, 2] = lam, k1, k2
        kap = math.hypot(k1, k2) if spatial else k1
        tb = math.atan2(k2, k1) if spatial and kap > 1e-12 else 0.0
        cb, sb = math.cos(tb), math.sin(tb)
        thb[k] = tb
        rkb = _rot_bend(rk, cb, sb)
        s = 0.0
        last = j1 + 1 if k == n_seg - 1 else j1
        for j in range(j0, last + 1):
            th = kap * s
            # x' = lam (1 - cos th) / kap, z' = lam sin th / kap, written stably.
            half = 0.5 * th
            sinc_h = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
            xp = lam * s * sinc_h * math.sin(half)
            zp = lam * s * sinc_h * math.cos(half)
            if j == last:
                # Frame and origin of the next segment's base.
                frame = np.empty((3, 3))
                _section_frame(rkb, cb, sb, th, frame)
                for i in range(3):
                    pk[i] += rkb[i, 0] * xp + rkb[i, 2] * zp
                rk = frame
                break
            _record(j, rkb, cb, sb, pk, th, xp, zp, lam, kap, 0.0, 0.0, 0.0, 0.0, pos, rot,
                    lam_o, kap_o, mom, nax_o)
            if j < j1:
                s += h[j]
    return ST_OK, -1


@njit
def closed_form_sections(law_id, lc, lo, hi, seg_a, ax, ay, p, spatial, guess):
    """Structurally minimal unloaded sections (Eqs. 16-28): zero force in every actuator.

    Each actuator sits at its free-contraction strain eps_FC(P) (Eqs. 18, 25); Eq. 7 then
    gives (lam, k1, k2) linearly.  Returns False where eps_FC does not exist.
    """
    for k in range(len(seg_a) - 1):
        a0 = seg_a[k]
        e0 = free_contraction_strain(law_id, lc, p[a0], lo, hi)
        e1 = free_contraction_strain(law_id, lc, p[a0 + 1], lo, hi)
        if not (math.isfinite(e0) and math.isfinite(e1)):
            return False
        if not spatial:
            kx = (e0 - e1) / (ax[a0 + 1] - ax[a0])
            guess[k, 0], guess[k, 1], guess[k, 2] = 1.0 + e0 + ax[a0] * kx, kx, 0.0
            continue
        e2 = free_contraction_strain(law_id, lc, p[a0 + 2], lo, hi)
        if not math.isfinite(e2):
            return False
        m = np.empty((3, 3))
        rhs = np.array([e0, e1, e2])
        for i in range(3):
            m[i, 0], m[i, 1], m[i, 2] = 1.0, -ax[a0 + i], -ay[a0 + i]
        v = np.linalg.solve(m, rhs)
        guess[k, 0], guess[k, 1], guess[k, 2] = 1.0 + v[0], v[1], v[2]
    return True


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


@njit
def solve_packed(mode, u, J, have_j, uscale, rscale, tol, max_iter, alpha, pch, I, G, LI, LF,
                 OUT, REG, guess):
    """Single entry point over packed arrays (one cheap dispatch from Python).

    ``mode`` 0: shooting (``u``, ``J`` updated in place); 1: constant curvature; 2: closed
    form for structurally minimal sections, then constant curvature.
    Layouts are built by ``_compile.pack``.  Returns (status, iterations, evaluations,
    residual norm, failed node).
    """
    law_id, spatial, n_seg, n_g, n_st, n_a, n_lc = I[0], I[1] == 1, I[2], I[3], I[4], I[5], I[6]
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
    lo, hi, dom_lo, dom_hi = G[0], G[1], G[2], G[3]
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
    p = np.empty(n_g)
    for i in range(n_g):
        p[i] = pch[g_ch[i]]
    fp = np.empty(n_a)
    for i in range(n_a):
        fp[i] = pch[a_ch[i]]
    n = n_st + 1
    pos = OUT[0:3 * n].reshape((n, 3))
    o = 3 * n
    rot = OUT[o:o + 9 * n].reshape((n, 3, 3))
    o += 9 * n
    lam_o = OUT[o:o + n]
    kap_o = OUT[o + n:o + 2 * n]
    nax_o = OUT[o + 2 * n:o + 3 * n]
    bpr = OUT[o + 3 * n:o + 4 * n]
    o += 4 * n
    mom = OUT[o:o + 3 * n].reshape((n, 3))
    o += 3 * n
    thb = OUT[o:o + n_seg]
    o += n_seg
    strain = OUT[o:o + n * n_a].reshape((n, n_a))
    o += n * n_a
    force = OUT[o:o + n * n_a].reshape((n, n_a))
    o += n * n_a
    stats = OUT[o:o + 4]
    region = REG.reshape((n, n_a))
    an = np.empty(n_g)
    if mode == 2 and not closed_form_sections(law_id, lc, lo, hi, seg_a, ax, ay, p, spatial,
                                              guess):
        return SH_LOCAL_FAIL, 0, 0, 0.0, 0
    if mode >= 1:
        st, node = constant_curvature(law_id, lc, lo, hi, seg_a, ax, ay, aw, amaxs, p, seg_st,
                                      h, spatial, pos, rot, lam_o, kap_o, mom, nax_o, thb, guess)
        actuator_pass(law_id, lc, seg_f, seg_st, thb, fx, fy, fp, rot, lam_o, kap_o, mom, strain,
                      force, region, bpr)
        _stats(strain, dom_lo, dom_hi, bpr, stats)
        return (SH_CONVERGED if st == ST_OK else SH_LOCAL_FAIL), 0, 1, 0.0, node
    n_f, n_cab = LI[0], LI[1]
    n_m = 2 if spatial else 1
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
    A = (n_m, n_f, law_id, lc, lo, hi, seg_a, ax, ay, aw, amaxs, p, seg_st, h, fa, fm, fb,
         alpha, qm, qm_loc, f_loc, cab_t, cab_a, spatial, an)
    O = (pos, rot, lam_o, kap_o, mom, nax_o, thb)
    res = shoot(u, J, have_j, uscale, rscale, tol, max_iter, A, O)
    actuator_pass(law_id, lc, seg_f, seg_st, thb, fx, fy, fp, rot, lam_o, kap_o, mom, strain,
                  force, region, bpr)
    _stats(strain, dom_lo, dom_hi, bpr, stats)
    return res
