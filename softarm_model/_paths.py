# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Solution paths behind :func:`~.statics.solve`: the unloaded shape, the cold guess, one
shooting run through the packed kernel entry, and the bounded continuations (load from zero,
then pressure under the full load) that a cold solve falls back to."""
from __future__ import annotations

import threading
from typing import Optional

import numpy as np

from . import _entry as en
from . import _newton as nw
from ._compile import CompiledArm, compile_arm, compile_loads
from ._layout import packed_view, tangent
from .design import Arm

_MAX_CONTINUATION = 200       # continuation steps
_MAX_EVALUATIONS = 3000        # arm integrations one continuation may spend
_COLD_ITER = 10             # Newton iterations a cold start gets before continuation
#: Largest continuation step [fraction of the load or pressures] whose Newton may need
#: damping or more than :data:`FOLLOW_MAX_ITER` iterations: a longer one is halved instead.
#: Such a step has left the neighbourhood of the path and may land on another branch (one
#: 25 % step of full Newton steps once jumped across an imperfect sideways bifurcation at
#: 13.5 % of the load, onto a branch that folds at 90.7 %).  Measured over 600 random 3-D
#: scenes (2026-12-15): cold answers off a 400-step load ramp's end 168 -> 67, unstable
#: ones 135 -> 52, at about twice the solve time there.
FOLLOW_DAMPED_STEP = 0.02
FOLLOW_MAX_ITER = 4
#: The first continuation step and the longest one (fractions).  A first step of 0.25 from
#: the unloaded shape once took four full Newton steps onto another branch that folds at
#: 79 % of the load, while the load path goes on to 100 % (``planar_20mm`` nearly
#: unpressurized under 1.2 N sideways).  Over 600 random 3-D scenes (2026-12-15) a first
#: step of 0.125 took the continuation answers off a 400-step ramp's end 32 -> 4, unstable
#: ones 12 -> 1, false load_beyond_capacity 23 -> 16; 0.0625 gave the same counts, and a
#: longest step of 0.25 instead of 0.5 changed none.
FOLLOW_FIRST_STEP = 0.125
FOLLOW_MAX_STEP = 0.5


def _buffers(ca: CompiledArm):
    """Fresh output buffers (floats NaN, regions -1), copied from templates kept per arm."""
    tmpl = ca.__dict__.get('_out_template')
    if tmpl is None:
        tmpl = ca.__dict__['_out_template'] = (
            np.full(ca.n_out, np.nan), np.full(ca.n_nodes * ca.n_actuators, -1, np.int64))
    return tmpl[0].copy(), tmpl[1].copy()


def _view(ca: CompiledArm, out, name: str) -> np.ndarray:
    """One named view into the packed output buffers (:data:`._layout.OUT_FIELDS`)."""
    return packed_view(ca.view_index, out[0], out[1], name)


_NO_LOADS = (np.zeros(2, np.int64), np.zeros(0))


def _section_guess(ca: CompiledArm) -> np.ndarray:
    """Starting sections (lam, k1, k2) = (1, 0, 0) per segment for the unloaded shape: a
    fresh copy (the kernel writes its solutions there)."""
    guess = ca.__dict__.get('_unloaded_guess')
    if guess is None:
        guess = ca.__dict__['_unloaded_guess'] = np.zeros((len(ca.seg_a) - 1, 3))
        guess[:, 0] = 1.0
    return guess.copy()


def _unloaded(ca: CompiledArm, p, out, closed_form: bool):
    """Constant-curvature shape; the section state from the closed form when asked."""
    guess = _section_guess(ca)
    st, _it, _fe, _norm, node = _entry(ca)(
        en.MODE_CLOSED_FORM if closed_form else en.MODE_CONSTANT_CURVATURE, _EMPTY, _EMPTY2,
        False, _EMPTY, _EMPTY, 0.0, 0, 0.0, p, ca.I, ca.G, *_NO_LOADS, ca.out_offsets, out[0],
        out[1], guess, *NO_TANGENT_ARGS, *NO_TANGENT_ARGS)
    return st, node


def _entry(ca: CompiledArm):
    """The packed kernel entry for this arm's law (built-in or a CustomLaw)."""
    if ca.law_id in (0, 1):
        return en.solve_packed
    from ._custom import solve_packed_for
    return solve_packed_for(ca.arm.law.kernel())


_EMPTY = np.zeros(0)
_EMPTY2 = np.zeros((0, 0))
NO_TANGENT = tangent(0, 0, 0, 0, 0)      # no sensitivities: the tangent code is skipped
NO_TANGENT_ARGS = (NO_TANGENT.header, NO_TANGENT.buf)


EXACT_NEWTON = True     # fresh Jacobians from the variational equations (not differences)


def has_tangents(n_m: int) -> bool:
    """Whether the kernel for ``n_m`` base-moment unknowns carries variational equations:
    all three do (planar 1, fixed plane 2, free plane 3)."""
    return n_m in (1, 2, 3)


def _newton_tangent(ca, n_m, n_u):
    """The residual-only tangent of the shooting unknowns, scratch cached per arm, size
    and thread (two threads solving one arm each get their own)."""
    key = ('_newton_tangent', n_m, n_u, threading.get_ident())
    tg = ca.__dict__.get(key)
    if tg is None:
        tg = ca.__dict__[key] = tangent(n_u, n_u, 0, len(ca.group_channel), n_u, n_m,
                                        n_u - n_m)
    return tg


def _scales(ca, cl, n_m: int, n: int):
    """The shooting scales (unknowns, residual) of a load case: moments per arm length."""
    key = ('_shoot_scales', n_m, n)
    scales = cl.__dict__.get(key)
    if scales is None:
        fscale = max(1.0, float(np.abs(cl.fa).max(initial=0.0)), float(cl.cab_t.sum()),
                     float(np.abs(cl.f_loc).sum()))
        uscale = np.full(n, fscale)
        uscale[:n_m] *= ca.length
        rscale = np.ones(n)
        rscale[:n_m] /= ca.length
        scales = cl.__dict__[key] = (uscale, rscale)      # read-only in the kernel
    return scales


def _shoot(ca, cl, p, out, u, jac, have_j, alpha, n_m, tol, max_iter, tg=None,
           finish_plain=False, cold=False, exact_first=False):
    """One shooting run through the kernel entry (``u``, ``jac`` in place).  ``cold``: from
    the cold guess on the unloaded shape, both computed in the same call (``u`` is
    overwritten; ``_entry.MODE_COLD_START``: no evaluation where the unloaded shape fails);
    ``finish_plain``, ``exact_first``: the flags ``_entry.MODE_FINISH_PLAIN``,
    ``MODE_EXACT_FIRST``."""
    n = len(u)
    have_j = have_j and not cold        # a cold start has no Jacobian yet
    scales = _scales(ca, cl, n_m, n)
    tgn = (_newton_tangent(ca, n_m, n) if has_tangents(n_m) and EXACT_NEWTON
           else NO_TANGENT)
    mode = ((en.MODE_SHOOT_FREE if n_m == 3 else en.MODE_SHOOT_FIXED)
            + (en.MODE_FINISH_PLAIN if finish_plain else 0)
            + (en.MODE_COLD_START if cold else 0) + (en.MODE_EXACT_FIRST if exact_first else 0))
    return _entry(ca)(mode, u, jac, have_j,
                      scales[0], scales[1], tol, max_iter, float(alpha), p, ca.I, ca.G, cl.LI,
                      cl.LF, ca.out_offsets, out[0], out[1],
                      _section_guess(ca) if cold else _EMPTY2,
                      *(NO_TANGENT_ARGS if tg is None else (tg.header, tg.buf)), tgn.header,
                      tgn.buf)


#: A cold solve first runs Newton on a grid this many times coarser (at least one RK4 step
#: per plate interval), then on the requested grid from that answer and its Jacobian.
COARSE_FACTOR = 3
#: Scaled shooting residual [N] the coarse pass stops at: its answer is a start, off the
#: fine grid's by the coarse discretization error anyway (measured: a tighter stop costs
#: coarse iterations and saves no fine ones).
COARSE_TOL = 1e-3


#: The fine pass of a planar cold solve takes the exact Jacobian at its first evaluation
#: (then Broyden updates on plain ones) instead of the coarse grid's: that one was 10 % off
#: the fine grid's (``planar_30mm`` at 80 kPa under 0.67 N: 0.343 against 0.380), so
#: the first step only cut the error tenfold.  Measured on the bench scenes (best of 4
#: interleaved runs): two segments 176 -> 155 us, tip load 112 -> 113 us, cable 100 ->
#: 102 us; an evaluation with tangents costs 1.3 plain ones.
FINE_EXACT_FIRST = True


def _coarse_grid(ca: CompiledArm) -> Optional[CompiledArm]:
    """The grid of ``ca``'s coarse pass, or None where it would not be coarser (2/3 of the
    nodes at most)."""
    coarse = ca.__dict__.get('_coarse_grid', False)
    if coarse is False:
        coarse = compile_arm(ca.arm, max(1, ca.steps // COARSE_FACTOR), three_d=ca.spatial)
        if 3 * coarse.n_nodes > 2 * ca.n_nodes:
            coarse = None
        ca.__dict__['_coarse_grid'] = coarse
    return coarse


def _cold_solve(ca, cl, loads, p, out, n_m, n_u, tol, max_iter):
    """A cold start: Newton from the loads on the unloaded shape (``_entry.cold_guess``) on
    ``ca``'s grid, at most ``_COLD_ITER`` iterations (a start far from the answer may wander
    to another branch: where Newton does not settle, the caller follows the load
    continuously instead).

    The unloaded shape and the guess are computed in the kernel call that shoots
    (``_shoot(cold=True)``).  Planar arms (the planar kernel, ``n_m = 1``) run it on the
    coarse grid first (:func:`_coarse_grid`, to :data:`COARSE_TOL`), then on ``ca``'s from
    the coarse answer (the exact Jacobian at its first evaluation, :data:`FINE_EXACT_FIRST`,
    then Broyden updates), where ``max_iter`` leaves room for all three runs.  The coarse
    answer is taken only where every coarse Newton step was a full one (the guess inside
    its Newton basin); otherwise, or where a run fails, Newton from the guess on ``ca``'s
    grid follows (from zero unknowns where the pressures leave no unloaded shape).  Not in
    3-D: there the coarse grid's basins differ from the fine one's (a hostile pass found
    3.8 % of random 3-D scenes on another equilibrium, some unstable, and scenes without
    an equilibrium on the load path reported converged), while in-plane scenes agreed.
    In 3-D the direct solve finishes on plain evaluations (``_newton.EXACT_UNTIL``).
    ``loads=None``: no coarse pass.
    Returns (status, iterations, evaluations, norm, node, u, jac); the counts include
    the coarse pass.
    """
    first = min(max_iter, _COLD_ITER)
    iters = nfev = 0
    coarse = (_coarse_grid(ca) if loads is not None and n_m == 1
              and max_iter >= 3 * _COLD_ITER else None)
    if coarse is not None:
        clc = compile_loads(coarse, loads)
        key = ('_scratch_out', threading.get_ident())    # the coarse outputs never escape
        out_c = coarse.__dict__.get(key)
        if out_c is None:
            out_c = coarse.__dict__[key] = _buffers(coarse)
        u, jac = np.zeros(n_u), np.zeros((n_u, n_u))
        status, iters, nfev, _norm, _node = _shoot(coarse, clc, p, out_c, u, jac, False, 1.0,
                                                   n_m, max(tol, COARSE_TOL), first, cold=True)
        if status == nw.SH_CONVERGED and nfev == iters + 1:     # full steps only
            status, it, fe, norm, node = _shoot(ca, cl, p, out, u, jac, True, 1.0, n_m,
                                                tol, first, exact_first=FINE_EXACT_FIRST)
            iters, nfev = iters + it, nfev + fe
            if status == nw.SH_CONVERGED:
                return status, iters, nfev, norm, node, u, jac
    u, jac = np.zeros(n_u), np.zeros((n_u, n_u))
    status, it, fe, norm, node = _shoot(ca, cl, p, out, u, jac, False, 1.0, n_m, tol, first,
                                        finish_plain=True, cold=True)
    if fe == 0:         # no unloaded shape at these pressures: Newton from zero unknowns
        status, it, fe, norm, node = _shoot(ca, cl, p, out, u, jac, False, 1.0, n_m, tol,
                                            first, finish_plain=True)
    return status, iters + it, nfev + fe, norm, node, u, jac


def _fixed_plane_twist(ca, cl, out, tol) -> Optional[str]:
    """The fixed plane shoots on two base-moment components and matches the tip moment
    across the tip section only: a tip torque about the arm axis is left unbalanced.  Say
    so (not converged) instead of returning that answer."""
    rt = _view(ca, out, 'rotations')[-1]
    d = _view(ca, out, 'internal_moment')[-1] - (cl.qm + rt @ cl.qm_loc)
    twist = abs(float(d @ rt[:, 2]))
    # In-plane loads leave ~1e-8 N m here (the base moment is met to tol); loads out of the
    # plane leave 1e-3 N m and more.  100 x tol separates the two by four decades.
    if twist / ca.length <= 100.0 * tol:
        return None
    return (f"fixed_plane_twist ({twist:.3g} N m of tip torque about the arm axis left "
            "unbalanced: the single bend plane cannot carry it; use bend_plane='free')")


def _has_width(arm: Arm) -> bool:
    """True if every segment has actuators off the x axis (out-of-plane stiffness)."""
    return all(not seg.is_collinear() for seg in arm.segments)


def _follow(shoot_at, u, jac, have_j):
    """Adaptive natural-parameter continuation of a fraction 0 -> 1 (bounded); a step
    longer than :data:`FOLLOW_DAMPED_STEP` counts only where its Newton took full steps,
    at most :data:`FOLLOW_MAX_ITER` of them.  Each step starts at the last answer, not at
    a prediction: a secant predictor (session 7) halved the continuation's time and put 3
    more of 600 random 3-D answers on the load path, but it stepped over folds: 50 of the
    stress run's 1184 beyond-capacity scenes then converged where 400-step warm ramps on
    both protocols fail, and a corrector-distance test (half the predictor's step) did not
    catch them.

    ``shoot_at(frac, u, jac, have_j)`` solves at ``frac`` from ``u``/``jac`` in place and
    returns (status, iterations, evaluations, norm, node).  Returns (status, fraction
    reached, iterations, evaluations, norm, node, u, jac, budget_spent).
    """
    frac, d, iters, nfev = 0.0, FOLLOW_FIRST_STEP, 0, 0
    status, norm, node = nw.SH_CONVERGED, 0.0, -1
    for _ in range(_MAX_CONTINUATION):
        f_try = min(1.0, frac + d)
        u_try, j_try = u.copy(), jac.copy()
        status, it, fe, norm, node = shoot_at(f_try, u_try, j_try, have_j)
        iters, nfev = iters + it, nfev + fe
        if (status == nw.SH_CONVERGED and f_try - frac > FOLLOW_DAMPED_STEP
                and (fe > it + 1 or it > FOLLOW_MAX_ITER)):
            status = nw.SH_STALLED          # left the path: a shorter step (the constant)
        if status == nw.SH_CONVERGED:
            frac, u, jac, have_j = f_try, u_try, j_try, True
            if frac >= 1.0:
                return status, frac, iters, nfev, norm, node, u, jac, False
            d = min(FOLLOW_MAX_STEP, 1.5 * d)
        else:
            d *= 0.5
            if d < 1.0 / 4096:
                break
        if nfev > _MAX_EVALUATIONS:
            return status, frac, iters, nfev, norm, node, u, jac, True
    return status, frac, iters, nfev, norm, node, u, jac, False


def _pressure_continuation(ca, cl, p, out, n_m, n_u, tol, max_iter):
    """Pressure continuation under the full load from zero pressure (bounded, adaptive).

    The zero-pressure state is found as a cold solve finds one: Newton from the loads on
    the straight arm, then load continuation."""
    status, iters, nfev, norm, node, u, jac = _cold_solve(ca, cl, None, 0.0 * p, out, n_m, n_u,
                                                          tol, max_iter)
    if status != nw.SH_CONVERGED:
        status, it, fe, norm, node, u, jac = _continuation(ca, cl, 0.0 * p, out, n_m, n_u,
                                                           tol, max_iter)
        iters, nfev = iters + it, nfev + fe
    if status != nw.SH_CONVERGED:
        return 'no equilibrium at zero pressure', iters, nfev, norm, node, u, jac
    status, beta, it, fe, norm, node, u, jac, _spent = _follow(
        lambda b, u_, j_, hj: _shoot(ca, cl, b * p, out, u_, j_, hj, 1.0, n_m, tol, max_iter),
        u, jac, True)
    iters, nfev = iters + it, nfev + fe
    if status == nw.SH_CONVERGED and beta >= 1.0:
        return status, iters, nfev, norm, node, u, jac
    return (f'followed to {100 * beta:.1f} % of the pressures', iters, nfev, norm, node, u,
            jac)


def _continuation(ca, cl, p, out, n_m, n_u, tol, max_iter):
    """Load continuation from zero load with adaptive steps (bounded)."""
    status, alpha, iters, nfev, norm, node, u, jac, spent = _follow(
        lambda a, u_, j_, hj: _shoot(ca, cl, p, out, u_, j_, hj, a, n_m, tol, max_iter),
        np.zeros(n_u), np.zeros((n_u, n_u)), False)
    if status == nw.SH_CONVERGED and alpha >= 1.0:
        return status, iters, nfev, norm, node, u, jac
    if spent:
        return (f'iteration_limit (evaluation budget {_MAX_EVALUATIONS} spent at '
                f'{100 * alpha:.1f} % of the load)', iters, nfev, norm, node, u, jac)
    fail = 'load_beyond_capacity' if alpha > 0.0 else nw.SH_REASONS[status]
    return (f'{fail} (equilibrium followed to {100 * alpha:.1f} % of the load)', iters, nfev,
            norm, node, u, jac)
