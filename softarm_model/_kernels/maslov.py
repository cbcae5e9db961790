# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The stability index of an equilibrium from its Jacobi fields (conjugate points).

Under dead loads the equilibrium is a stationary point of the total potential energy; its
index (the number of unstable directions of the second variation) follows from the
linearized equations the kernels already integrate (the Jacobi equation).  For a
cantilever (clamped base, free tip) the count runs from the free end (Manning, SIAM Rev.
2009; Dhanakoti, arXiv 2407.07601): take the Jacobi fields that satisfy the linearized tip
condition (tip moment unchanged: ``X(L) = I``, ``P(L) = 0``) and count the points ``s`` in
``(0, L)`` where their rotation part ``X(s)`` is singular (conjugate points).  With the
bending compliance positive (Legendre), every such crossing counts +1 as the interval
``[s, L]`` grows.

Here the Jacobi fields come from the forward variational equations: ``2n`` directions from
the base (``n`` base-moment ones, ``n`` base-rotation ones) give the fundamental matrix
``Phi(s)`` in the canonical pair ``(omega, p = dM - omega x M / 2)`` (rotation vector and
moment in the base frame; the exponential chart of SO(3) makes the pair canonical), and
the tip family is ``Z(s) = Phi(s) Phi(L)^-1 [I; 0]``.  The crossings are counted by the
Maslov phase ``theta(s) = arg det(X + i P)``, unwrapped from the tip to the base, and the
Prufer angles ``phi_k = atan(eig(P X^-1))`` at the base:

    index = (theta(0) - theta(L) - sum_k phi_k) / pi,

exact for crossings of any multiplicity (the upright spatial arm buckles in two directions
at once), as long as the grid resolves the phase (each step turns it by less than pi:
:func:`maslov_index` reports the largest step).  A symplectic scaling ``omega -> a omega``,
``p -> p / a`` (per component) balances the rotation speed of the phase.

The kernel works on fixed-size scratch (``scr``, :data:`.layout.MASLOV_SCRATCH` floats): no
arrays are created (n <= 3: 6 x 6 elimination, 3 x 3 complex determinants and closed-form symmetric
eigenvalues by hand).
"""
import math

from .jit import njit

#: Floats of the scratch buffer :func:`maslov_index` needs.


@njit(inline=True)
def _omega_p(node, rot, mom, j, d, k):
    """(omega_k, p_k) of direction ``d`` at node ``j``: the small rotation of the frame
    (omega = 1/2 sum_i e_i x de_i; frame columns in node rows 3-11) and the canonical
    moment p = dM - omega x M / 2, component ``k`` (base frame)."""
    w0 = 0.0
    w1 = 0.0
    w2 = 0.0
    for i in range(3):
        e0, e1, e2 = rot[j, 0, i], rot[j, 1, i], rot[j, 2, i]
        d0, d1, d2 = node[j, 3 + 3 * i, d], node[j, 4 + 3 * i, d], node[j, 5 + 3 * i, d]
        w0 += 0.5 * (e1 * d2 - e2 * d1)
        w1 += 0.5 * (e2 * d0 - e0 * d2)
        w2 += 0.5 * (e0 * d1 - e1 * d0)
    m0, m1, m2 = mom[j, 0], mom[j, 1], mom[j, 2]
    if k == 0:
        return w0, node[j, 12, d] - 0.5 * (w1 * m2 - w2 * m1)
    if k == 1:
        return w1, node[j, 13, d] - 0.5 * (w2 * m0 - w0 * m2)
    return w2, node[j, 14, d] - 0.5 * (w0 * m1 - w1 * m0)


@njit(inline=True)
def _cdet(xr, xi, n):
    """(real, imag) of det(xr + i xi) for n x n (n <= 3) row-major scratch."""
    if n == 1:
        return xr[0], xi[0]
    if n == 2:
        ar, ai, br, bi = xr[0], xi[0], xr[1], xi[1]
        cr, ci, dr, di = xr[2], xi[2], xr[3], xi[3]
        return (ar * dr - ai * di) - (br * cr - bi * ci), (ar * di + ai * dr) - (br * ci + bi * cr)
    re = 0.0
    im = 0.0
    for c in range(3):                  # cofactor expansion along the first row
        c1, c2 = (c + 1) % 3, (c + 2) % 3
        # minor = m[1,c1] m[2,c2] - m[1,c2] m[2,c1]
        pr = xr[3 + c1] * xr[6 + c2] - xi[3 + c1] * xi[6 + c2]
        pi = xr[3 + c1] * xi[6 + c2] + xi[3 + c1] * xr[6 + c2]
        qr = xr[3 + c2] * xr[6 + c1] - xi[3 + c2] * xi[6 + c1]
        qi = xr[3 + c2] * xi[6 + c1] + xi[3 + c2] * xr[6 + c1]
        mr, mi = pr - qr, pi - qi
        re += xr[c] * mr - xi[c] * mi
        im += xr[c] * mi + xi[c] * mr
    return re, im


@njit(inline=True)
def _sym_eig_atan_sum(a, n):
    """sum_k atan(lambda_k) over the eigenvalues of the symmetric n x n ``a`` (row-major,
    symmetrized by the caller), n <= 3, in closed form."""
    if n == 1:
        return math.atan(a[0])
    if n == 2:
        tr, det = a[0] + a[3], a[0] * a[3] - a[1] * a[2]
        disc = math.sqrt(max(0.25 * tr * tr - det, 0.0))
        return math.atan(0.5 * tr + disc) + math.atan(0.5 * tr - disc)
    # Trigonometric solution of the characteristic cubic (real roots for symmetric a).
    p1 = a[1] * a[1] + a[2] * a[2] + a[5] * a[5]
    q = (a[0] + a[4] + a[8]) / 3.0
    if p1 == 0.0:
        return math.atan(a[0]) + math.atan(a[4]) + math.atan(a[8])
    p2 = (a[0] - q) ** 2 + (a[4] - q) ** 2 + (a[8] - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b0, b4, b8 = (a[0] - q) / p, (a[4] - q) / p, (a[8] - q) / p
    b1, b2, b5 = a[1] / p, a[2] / p, a[5] / p
    r = 0.5 * (b0 * (b4 * b8 - b5 * b5) - b1 * (b1 * b8 - b5 * b2) + b2 * (b1 * b5 - b4 * b2))
    r = min(1.0, max(-1.0, r))
    phi = math.acos(r) / 3.0
    e1 = q + 2.0 * p * math.cos(phi)
    e3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    e2 = 3.0 * q - e1 - e3
    return math.atan(e1) + math.atan(e2) + math.atan(e3)


@njit
def maslov_index(node, rot, mom, cols_r, cols_m, comps, scale, scr, out):
    """The conjugate-point count of an equilibrium (module docstring).

    ``node`` (n_nodes, 15, nd): state tangents at every node (free-kernel rows p, e_x, e_y,
    e_z, M); ``rot`` (n_nodes, 3, 3) frames and ``mom`` (n_nodes, 3) moments [N m];
    ``cols_r`` / ``cols_m``: the directions started by a base rotation / a base moment, one
    per component in ``comps`` (base-frame components of omega and dM: (1,) in the plane,
    (0, 1, 2) in 3-D); ``scale`` (per component): the symplectic scaling; ``scr``:
    :data:`.layout.MASLOV_SCRATCH` floats.  ``out`` <- (index as a float: an integer where
    the count is resolved, NaN at a critical state; largest phase step [rad]; asymmetry of
    P X^-1 at the base, relative; estimated relative loss of accuracy of Phi(L)^-1).
    """
    n = len(comps)
    m = 2 * n
    nn = node.shape[0]
    A = scr[0:36]             # Phi(L) (m x m), then its elimination
    C = scr[36:54]            # Phi(L)^-1 [I; 0] (m x n)
    F = scr[54:90]            # Phi(s) at one node (m x m, rows omega then p)
    xr = scr[90:99]
    xi = scr[99:108]
    wk = scr[108:117]
    wk2 = scr[117:126]
    piv = scr[126:132]
    # Phi(L), and the loss estimate from its size (symplectic up to the RK4 error).
    big = 0.0
    for c in range(m):
        d = cols_r[c] if c < n else cols_m[c - n]
        for r in range(n):
            w, p = _omega_p(node, rot, mom, nn - 1, d, comps[r])
            A[r * m + c] = scale[r] * w
            A[(n + r) * m + c] = p / scale[r]
            big = max(big, abs(A[r * m + c]), abs(A[(n + r) * m + c]))
    out[3] = 2.2e-16 * big * big
    for r in range(m):
        for c in range(n):
            C[r * n + c] = 1.0 if r == c else 0.0
    # Gaussian elimination with partial pivoting on A, applied to C.
    for k in range(m):
        pk, best = k, abs(A[k * m + k])
        for r in range(k + 1, m):
            if abs(A[r * m + k]) > best:
                pk, best = r, abs(A[r * m + k])
        if best == 0.0 or not math.isfinite(best):
            out[0], out[1], out[2] = math.nan, 0.0, math.nan
            return
        piv[0] = pk
        if pk != k:
            for c in range(m):
                A[k * m + c], A[pk * m + c] = A[pk * m + c], A[k * m + c]
            for c in range(n):
                C[k * n + c], C[pk * n + c] = C[pk * n + c], C[k * n + c]
        for r in range(k + 1, m):
            f = A[r * m + k] / A[k * m + k]
            if f != 0.0:
                for c in range(k + 1, m):
                    A[r * m + c] -= f * A[k * m + c]
                for c in range(n):
                    C[r * n + c] -= f * C[k * n + c]
    for k in range(m - 1, -1, -1):
        for c in range(n):
            acc = C[k * n + c]
            for q in range(k + 1, m):
                acc -= A[k * m + q] * C[q * n + c]
            C[k * n + c] = acc / A[k * m + k]
    total = 0.0
    prev = 0.0
    worst = 0.0
    for j in range(nn - 1, -1, -1):
        for c in range(m):
            d = cols_r[c] if c < n else cols_m[c - n]
            for r in range(n):
                w, p = _omega_p(node, rot, mom, j, d, comps[r])
                F[r * m + c] = scale[r] * w
                F[(n + r) * m + c] = p / scale[r]
        for r in range(n):
            for c in range(n):
                x = 0.0
                y = 0.0
                for q in range(m):
                    x += F[r * m + q] * C[q * n + c]
                    y += F[(n + r) * m + q] * C[q * n + c]
                xr[r * n + c] = x
                xi[r * n + c] = y
        dr, di = _cdet(xr, xi, n)
        th = math.atan2(di, dr)
        if j < nn - 1:
            step = th - prev
            while step > math.pi:
                step -= 2.0 * math.pi
            while step <= -math.pi:
                step += 2.0 * math.pi
            total += step
            worst = max(worst, abs(step))
        prev = th
    # Prufer angles at the base: eig(P X^-1), X = xr, P = xi (the base node's).
    det = _rdet(xr, n)
    size = 0.0
    for r in range(n * n):
        size = max(size, abs(xr[r]))
    if not abs(det) > 1e-13 * size ** n:          # X(0) singular: a critical state
        out[0], out[1], out[2] = math.nan, worst, math.nan
        return
    _rinv(xr, n, det, wk)                         # wk <- X^-1
    asym = 0.0
    mag = 0.0
    for r in range(n):
        for c in range(n):
            acc = 0.0
            for q in range(n):
                acc += xi[r * n + q] * wk[q * n + c]
            wk2[r * n + c] = acc
    for r in range(n):
        for c in range(n):
            asym = max(asym, abs(wk2[r * n + c] - wk2[c * n + r]))
            mag = max(mag, abs(wk2[r * n + c]))
    for r in range(n):
        for c in range(r + 1, n):
            v = 0.5 * (wk2[r * n + c] + wk2[c * n + r])
            wk2[r * n + c] = v
            wk2[c * n + r] = v
    out[0] = (total - _sym_eig_atan_sum(wk2, n)) / math.pi
    out[1] = worst
    out[2] = asym / max(mag, 1e-300)


@njit(inline=True)
def _rdet(a, n):
    if n == 1:
        return a[0]
    if n == 2:
        return a[0] * a[3] - a[1] * a[2]
    return (a[0] * (a[4] * a[8] - a[5] * a[7]) - a[1] * (a[3] * a[8] - a[5] * a[6])
            + a[2] * (a[3] * a[7] - a[4] * a[6]))


@njit(inline=True)
def _rinv(a, n, det, out):
    """out <- a^-1 (n <= 3, row-major) by cofactors."""
    if n == 1:
        out[0] = 1.0 / a[0]
        return
    if n == 2:
        out[0], out[1], out[2], out[3] = a[3] / det, -a[1] / det, -a[2] / det, a[0] / det
        return
    out[0] = (a[4] * a[8] - a[5] * a[7]) / det
    out[1] = (a[2] * a[7] - a[1] * a[8]) / det
    out[2] = (a[1] * a[5] - a[2] * a[4]) / det
    out[3] = (a[5] * a[6] - a[3] * a[8]) / det
    out[4] = (a[0] * a[8] - a[2] * a[6]) / det
    out[5] = (a[2] * a[3] - a[0] * a[5]) / det
    out[6] = (a[3] * a[7] - a[4] * a[6]) / det
    out[7] = (a[1] * a[6] - a[0] * a[7]) / det
    out[8] = (a[0] * a[4] - a[1] * a[3]) / det
