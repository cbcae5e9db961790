# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Shooting runs behind :func:`~.statics.solve` (``_strategy`` decides which): the unloaded
shape, one shooting run or one evaluation through the packed kernel entry, its buffers and
scales, and the fixed plane's twist check."""
from __future__ import annotations

import threading

import numpy as np

from ._kernels import entry as en
from ._kernels import layout as kl
from ._kernels.compile import CompiledArm
from ._kernels.layout import packed_view, tangent
from .design import Arm


def _buffers(ca: CompiledArm):
    """Fresh output buffers (floats NaN, regions -1), copied from templates kept per arm."""
    tmpl = ca.__dict__.get('_out_template')
    if tmpl is None:
        tmpl = ca.__dict__['_out_template'] = (
            np.full(ca.n_out, np.nan), np.full(ca.n_nodes * ca.n_actuators, -1, np.int64))
    return tmpl[0].copy(), tmpl[1].copy()


def _view(ca: CompiledArm, out, name: str) -> np.ndarray:
    """One named view into the packed output buffers (:data:`._kernels.layout.OUT_FIELDS`)."""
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
    from ._kernels.entry import solve_packed_for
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
           finish_plain=False, cold=False, exact_first=False, contract=False,
           full_steps=False, tgn=None):
    """One shooting run through the kernel entry (``u``, ``jac`` in place).  ``cold``: from
    the cold guess on the unloaded shape, both computed in the same call (``u`` is
    overwritten; ``_kernels.entry.MODE_COLD_START``: no evaluation where the unloaded shape
    fails); ``finish_plain``, ``exact_first``, ``contract``: the flags
    ``_kernels.entry.MODE_FINISH_PLAIN``, ``MODE_EXACT_FIRST``, ``MODE_CONTRACT``."""
    n = len(u)
    have_j = have_j and not cold        # a cold start has no Jacobian yet
    scales = _scales(ca, cl, n_m, n)
    if tgn is None:     # the unknowns' tangents for fresh Jacobians (another may carry more)
        tgn = (_newton_tangent(ca, n_m, n) if has_tangents(n_m) and EXACT_NEWTON
               else NO_TANGENT)
    mode = ((en.MODE_SHOOT_FREE if n_m == 3 else en.MODE_SHOOT_FIXED)
            + (en.MODE_FINISH_PLAIN if finish_plain else 0)
            + (en.MODE_COLD_START if cold else 0) + (en.MODE_EXACT_FIRST if exact_first else 0)
            + (en.MODE_CONTRACT if contract else 0)
            + (en.MODE_FULL_STEPS if full_steps else 0))
    return _entry(ca)(mode, u, jac, have_j,
                      scales[0], scales[1], tol, max_iter, float(alpha), p, ca.I, ca.G, cl.LI,
                      cl.LF, ca.out_offsets, out[0], out[1],
                      _section_guess(ca) if cold else _EMPTY2,
                      *(NO_TANGENT_ARGS if tg is None else (tg.header, tg.buf)), tgn.header,
                      tgn.buf)


def _evaluate(ca, cl, p, out, u, alpha, n_m, tg=None):
    """One integration at ``u`` (no iteration): (ok, scaled residual, scaled exact
    Jacobian or None, residual norm, failed node).  ``tg``: a tangent with node rows to
    integrate instead of the residual-only one (its ``node`` arrays then hold the state
    tangents)."""
    n = len(u)
    scales = _scales(ca, cl, n_m, n)
    tgn = _newton_tangent(ca, n_m, n) if tg is None else tg
    jac = np.zeros((n, n))
    res = np.zeros((1, n))
    mode = (en.MODE_SHOOT_FREE if n_m == 3 else en.MODE_SHOOT_FIXED) + en.MODE_EVALUATE
    status, _it, _fe, norm, node = _entry(ca)(
        mode, u, jac, False, scales[0], scales[1], 0.0, 0, float(alpha), p, ca.I, ca.G, cl.LI,
        cl.LF, ca.out_offsets, out[0], out[1], res, tgn.header, tgn.buf, tgn.header,
        tgn.buf)
    ok = status == kl.SH_CONVERGED
    return ok, res[0], jac if ok and tgn.nd >= n else None, norm, node


def _fixed_plane_twist(ca, cl, out, tol) -> str | None:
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
    """True if every segment has actuators off the x axis (out-of-plane stiffness);
    memoized on the (immutable) arm."""
    hit = arm.__dict__.get('_has_width')
    if hit is None:
        hit = all(not seg.is_collinear() for seg in arm.segments)
        object.__setattr__(arm, '_has_width', hit)
    return hit
