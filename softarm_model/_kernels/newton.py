# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Shooting driver: Newton with backtracking and Broyden updates.

Where the integration has variational equations (every kernel, ``An.tg``), a cold start
runs plain Newton on the exact Jacobian that each evaluation carries (in 3-D until the
residual is below :data:`EXACT_UNTIL`, then Broyden updates on plain evaluations); a warm
start keeps its Broyden-updated Jacobian and takes a fresh exact one when a step fails.
Elsewhere fresh Jacobians are forward differences.  With ``A.tg`` set (sensitivities
asked for) every evaluation carries its tangents.
``A`` is a :class:`~.layout.ShootIn` and ``O`` a :class:`~.layout.NodeOut`; ``A.free``
picks the integrator (free bend plane or the paper's fixed plane).
"""
import math

import numpy as np

from .integrate_free import integrate_free
from .integrate_plane import ST_LOCAL_FAIL, ST_OK, integrate
from .jit import njit
from .layout import (
    SH_CONVERGED,
    SH_LOCAL_FAIL,
    SH_MAX_ITER,
    SH_NONFINITE,
    SH_NOT_CONTRACTING,
    SH_SINGULAR,
    SH_STALLED,
)

#: ``contract``: the first full Newton step's contraction (its simplified correction with
#: the old Jacobian over the step) must stay below this (Deuflhard, NLEQ's 1/2) ...
THETA_MAX = 0.5
#: ... and no step may be damped below this fraction (three halvings).
LAMBDA_MIN = 0.125
#: Scaled residual [N] below which a direct cold solve's exact Newton in 3-D (``n_m >= 2``,
#: ``finish_plain``) drops the variational equations, after a full step that cut the
#: residual tenfold: from the exact Jacobian there, Broyden updates on plain evaluations
#: finish (:data:`PLAIN_STEPS` of them at most), and the first step they fail brings exact
#: Newton back.  Inside Newton's quadratic region the iterates stay on the same root; an
#: evaluation with tangents costs 1.5 plain ones (the spatial bench scene's cold solve:
#: 436 -> 366 us, measured).  Not planar (planar cold solves keep exact Newton), and not
#: in a continuation step: the next step starts from its Jacobian, and with a
#: Broyden-updated one a load continuation once stepped past a fold onto an unstable
#: equilibrium.
EXACT_UNTIL = 1e-2
#: Plain steps a cold start's finish may take before exact Newton returns (from the next
#: evaluation on); the finish starts only where the iteration budget has room for them
#: and two exact steps more.  Broyden converges superlinearly, not quadratically: unbounded,
#: the finish took more iterations than exact Newton in 89 of 600 random 3-D scenes, and
#: missed a budget of 4 that exact Newton met in 25 (measured).
PLAIN_STEPS = 2


@njit
def _run(u, A, O, res):
    if A.free:
        return integrate_free(u, A, O, res)
    return integrate(u, A, O, res)


@njit
def _norm(r, rscale):
    out = 0.0
    for i in range(len(r)):
        out = max(out, abs(r[i]) * rscale[i])
    return out


@njit(allocates=True)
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
def solve_small(J, b, W, x):
    """``x`` <- J^-1 b by Gaussian elimination with partial pivoting (``W``: n x n scratch):
    the shooting systems have 1-6 unknowns, where LAPACK's call (and its threads) cost more
    than the arithmetic.  Returns False for an exactly singular or non-finite ``J``."""
    n = len(b)
    for i in range(n):
        x[i] = b[i]
        for j in range(n):
            W[i, j] = J[i, j]
    for k in range(n):
        piv, big = k, abs(W[k, k])
        for i in range(k + 1, n):
            if abs(W[i, k]) > big:
                piv, big = i, abs(W[i, k])
        if big == 0.0 or not math.isfinite(big):
            return False
        if piv != k:
            for j in range(n):
                W[k, j], W[piv, j] = W[piv, j], W[k, j]
            x[k], x[piv] = x[piv], x[k]
        for i in range(k + 1, n):
            f = W[i, k] / W[k, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    W[i, j] -= f * W[k, j]
                x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        acc = x[k]
        for j in range(k + 1, n):
            acc -= W[k, j] * x[j]
        x[k] = acc / W[k, k]
    for i in range(n):
        if not math.isfinite(x[i]):
            return False
    return True


@njit(allocates=True)
def _contraction(J, r_new, rscale, dh, W):
    """||J^-1 r_new|| / ||dh|| in scaled variables (the simplified Newton correction after
    a full step over the step: Deuflhard's contraction factor theta0)."""
    n = len(dh)
    b = np.empty(n)
    x = np.empty(n)
    for i in range(n):
        b[i] = -r_new[i] * rscale[i]
    if not solve_small(J, b, W, x):
        return math.inf
    num = 0.0
    den = 0.0
    for i in range(n):
        num += x[i] * x[i]
        den += dh[i] * dh[i]
    return math.sqrt(num / den) if den > 0.0 else math.inf


@njit
def _exact_jacobian(dres, uscale, rscale, J):
    """J <- the variational Jacobian of the residual in the unknowns (scaled)."""
    n = J.shape[0]
    for i in range(n):
        for j in range(n):
            J[i, j] = dres[i, j] * rscale[i] * uscale[j]


@njit(allocates=True)
def _fresh_jacobian(u, r, uscale, rscale, A, An, O, J):
    """A new Jacobian at ``u``: variational through ``An`` if it carries the unknowns'
    tangents, else forward differences.  Returns (ok, evaluations)."""
    n = len(u)
    if An.tg.nd >= n:
        rp = np.empty(n)
        st, _node = _run(u, An, O, rp)
        if st != ST_OK:
            return False, 1
        _exact_jacobian(An.tg.dres, uscale, rscale, J)
        return True, 1
    return _fd_jacobian(u, r, uscale, rscale, A, O, J)


@njit(allocates=True)
def shoot(u, J, have_j, uscale, rscale, tol, max_iter, A, O, An, finish_plain=False,
          exact_first=False, contract=False, full_steps=False):
    """Drive the shooting residual to ``tol`` (scaled norm); ``u`` and ``J`` update in place.
    ``finish_plain``: see :data:`EXACT_UNTIL`.  ``exact_first``: a start with a Jacobian
    (``have_j``) replaces it by the exact one at its first evaluation, then goes on with
    Broyden updates on plain evaluations.  ``contract``: the start is a continuation's
    predictor, taken only where Newton reaches from it (:data:`THETA_MAX`,
    :data:`LAMBDA_MIN`; else ``SH_NOT_CONTRACTING``); ``full_steps``: there, with no damped
    step at all (a warm step: a fold between the start and the new inputs makes Newton
    wander, and damped it once crossed one onto another branch).

    Returns (status, iterations, evaluations, residual norm, failed node).
    """
    n = len(u)
    plain = A
    dropped = True          # no variational equations to drop later
    plain_left = 0          # plain steps the finish has left (> 0: it runs)
    if not have_j and A.tg.nd < n and An.tg.nd >= n:
        dropped = A.n_m < 2 or not finish_plain     # cold start: exact Newton
        A = An
    first_exact = exact_first and have_j and A.tg.nd < n and An.tg.nd >= n
    r = np.empty(n)
    r_new = np.empty(n)
    st, node = _run(u, An if first_exact else A, O, r)
    nfev = 1
    if st != ST_OK:
        return SH_LOCAL_FAIL if st == ST_LOCAL_FAIL else SH_NONFINITE, 0, nfev, math.inf, node
    norm = _norm(r, rscale)
    fresh = False
    exact = A.tg.nd >= n
    if exact or first_exact:
        _exact_jacobian(An.tg.dres if first_exact else A.tg.dres, uscale, rscale, J)
        fresh = True
    elif not have_j:
        ok, k = _fresh_jacobian(u, r, uscale, rscale, A, An, O, J)
        nfev += k
        if not ok:
            return SH_LOCAL_FAIL, 0, nfev, norm, -1
        fresh = True
        if norm <= tol:
            # Converged at the guess: restore the outputs the Jacobian probes overwrote.
            _run(u, A, O, r)
            return SH_CONVERGED, 0, nfev + 1, norm, -1
    rh = np.empty(n)
    dh = np.empty(n)
    u_try = np.empty(n)
    W = np.empty((n, n))
    for it in range(max_iter):
        if norm <= tol:
            return SH_CONVERGED, it, nfev, norm, -1
        for i in range(n):
            rh[i] = -r[i] * rscale[i]
        good = solve_small(J, rh, W, dh)
        t = 1.0
        accepted = False
        if good:
            for _ls in range(12):
                for i in range(n):
                    u_try[i] = u[i] + t * dh[i] * uscale[i]
                st, node = _run(u_try, A, O, r_new)
                nfev += 1
                if contract and t == 1.0 and (it == 0 or full_steps):
                    # Deuflhard's monotonicity test: the first step's (and, for a warm
                    # step, every step's) simplified correction over the step, theta <= 1/2,
                    # which bounds the whole way from the start by twice its first step.
                    if st != ST_OK or _contraction(J, r_new, rscale, dh, W) > THETA_MAX:
                        return SH_NOT_CONTRACTING, it, nfev, norm, node
                if st == ST_OK:
                    nn = _norm(r_new, rscale)
                    if nn < (1.0 - 1e-4 * t) * norm or nn <= tol:
                        accepted = True
                        break
                t *= 0.5
                if contract and (t < LAMBDA_MIN or full_steps):
                    return SH_NOT_CONTRACTING, it, nfev, norm, node
        if not accepted:
            if fresh:
                return SH_STALLED if good else SH_SINGULAR, it, nfev, norm, node
            ok, k = _fresh_jacobian(u, r, uscale, rscale, A, An, O, J)
            nfev += k
            if not ok:
                return SH_LOCAL_FAIL, it, nfev, norm, -1
            fresh = True
            if plain_left > 0:            # not quadratic after all: exact Newton again
                A, exact, plain_left = An, True, 0
            continue
        if exact:                         # the accepted evaluation carried its Jacobian
            _exact_jacobian(A.tg.dres, uscale, rscale, J)
            fresh = True
            if (not dropped and nn <= EXACT_UNTIL and nn <= 0.1 * norm and t == 1.0
                    and max_iter - it - 1 >= PLAIN_STEPS + 2):
                A, exact, dropped, plain_left = plain, False, True, PLAIN_STEPS
        else:
            # Broyden's good update in scaled variables: the step taken, t dh (in dh).
            ss = 0.0
            for i in range(n):
                dh[i] *= t
                ss += dh[i] * dh[i]
            if ss > 0.0:
                for i in range(n):
                    corr = (r_new[i] - r[i]) * rscale[i]
                    for j in range(n):
                        corr -= J[i, j] * dh[j]
                    for j in range(n):
                        J[i, j] += corr * dh[j] / ss
            fresh = False
            if plain_left > 0:
                plain_left -= 1
                if plain_left == 0:       # the finish had its steps: exact Newton again
                    A, exact = An, True
        for i in range(n):
            u[i] = u_try[i]
            r[i] = r_new[i]
        norm = nn
    if norm <= tol:
        return SH_CONVERGED, max_iter, nfev, norm, -1
    return SH_MAX_ITER, max_iter, nfev, norm, -1


@njit(allocates=True)
def evaluate_once(u, J, uscale, rscale, A, O, out):
    """One integration at ``u`` (``entry.MODE_EVALUATE``): ``out[0, :n]`` <- the scaled
    residual, ``J`` <- the scaled exact Jacobian where ``A.tg`` carries the unknowns.
    Returns (status, 0, 1, scaled residual norm, failed node)."""
    n = len(u)
    r = np.empty(n)
    st, node = _run(u, A, O, r)
    if st != ST_OK:
        return SH_LOCAL_FAIL if st == ST_LOCAL_FAIL else SH_NONFINITE, 0, 1, math.inf, node
    for i in range(n):
        out[0, i] = r[i] * rscale[i]
    if A.tg.nd >= n:
        _exact_jacobian(A.tg.dres, uscale, rscale, J)
    return SH_CONVERGED, 0, 1, _norm(r, rscale), -1
