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
from ._kernels import ST_LOCAL_FAIL, ST_OK, integrate, section_solve
from ._law_kernels import law_eval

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
                     A[21], A[22], A[23], A[24], O[0], O[1], O[2], O[3], O[4], O[5], O[6],
                     O[7], O[8], O[9], O[10], res)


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
                       an, pos, rot, lam_o, kap_o, mom, nax_o, thb, strain, force, region,
                       bpr, guess):
    """Unloaded arm: one section solve per segment, exact arcs between nodes (Sec. 3.3).

    ``guess`` (n_seg, 3) holds (lam, k1, k2) starting values and receives the solutions.
    Returns (status, failed node).
    """
    rk = np.eye(3)
    pk = np.zeros(3)
    tmp = np.empty((3, 3))
    for k in range(len(seg_a) - 1):
        a0, a1, amax = seg_a[k], seg_a[k + 1], amaxs[k]
        j0, j1 = seg_st[k], seg_st[k + 1]
        if spatial:
            lam, kx, ky, ok, _it = section_solve(law_id, lc, lo, hi, a0, a1, ax, ay, p, aw,
                                                 amax, 3, 0.0, 0.0, 0.0, guess[k, 0],
                                                 guess[k, 1], guess[k, 2])
            kap = math.hypot(kx, ky)
            tb = math.atan2(ky, kx) if kap > 1e-12 else 0.0
            guess[k, 0], guess[k, 1], guess[k, 2] = lam, kx, ky
        else:
            lam, kap, _z, ok, _it = section_solve(law_id, lc, lo, hi, a0, a1, ax, ay, p, aw,
                                                  amax, 2, 0.0, 0.0, 0.0, guess[k, 0],
                                                  guess[k, 1], 0.0)
            tb = 0.0
            guess[k, 0], guess[k, 1] = lam, kap
        if not ok:
            return ST_LOCAL_FAIL, j0
        cb, sb = math.cos(tb), math.sin(tb)
        thb[k] = tb
        for i in range(a0, a1):
            an[i] = ax[i] * cb + ay[i] * sb
        rkb = np.empty((3, 3))
        for i in range(3):
            rkb[i, 0] = rk[i, 0] * cb + rk[i, 1] * sb
            rkb[i, 1] = -rk[i, 0] * sb + rk[i, 1] * cb
            rkb[i, 2] = rk[i, 2]
        s = 0.0
        last = j1 + 1 if k == len(seg_a) - 2 else j1
        for j in range(j0, last):
            th = kap * s
            # x' = lam (1 - cos th) / kap, z' = lam sin th / kap, written stably.
            half = 0.5 * th
            sinc_h = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
            xp = lam * s * sinc_h * math.sin(half)
            zp = lam * s * sinc_h * math.cos(half)
            for i in range(3):
                pos[j, i] = pk[i] + rkb[i, 0] * xp + rkb[i, 2] * zp
            c, sn = math.cos(th), math.sin(th)
            for i in range(3):
                en = rkb[i, 0] * c - rkb[i, 2] * sn
                rot[j, i, 0] = en * cb - rkb[i, 1] * sb
                rot[j, i, 1] = en * sb + rkb[i, 1] * cb
                rot[j, i, 2] = rkb[i, 0] * sn + rkb[i, 2] * c
            lam_o[j], kap_o[j], nax_o[j], bpr[j] = lam, kap, 0.0, 0.0
            mom[j, 0], mom[j, 1], mom[j, 2] = 0.0, 0.0, 0.0
            for i in range(a0, a1):
                e = lam - 1.0 - an[i] * kap
                f, _d, _dp, reg = law_eval(law_id, lc, e, p[i])
                strain[j, i], force[j, i], region[j, i] = e, f, reg
            if j < j1:
                s += h[j]
        # Next segment base: the frame and position at this segment's tip.
        th = kap * s
        half = 0.5 * th
        sinc_h = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
        xp = lam * s * sinc_h * math.sin(half)
        zp = lam * s * sinc_h * math.cos(half)
        c, sn = math.cos(th), math.sin(th)
        for i in range(3):
            pk[i] = pk[i] + rkb[i, 0] * xp + rkb[i, 2] * zp
            en = rkb[i, 0] * c - rkb[i, 2] * sn
            tmp[i, 0] = en * cb - rkb[i, 1] * sb
            tmp[i, 1] = en * sb + rkb[i, 1] * cb
            tmp[i, 2] = rkb[i, 0] * sn + rkb[i, 2] * c
        rk = tmp.copy()
    return ST_OK, -1
