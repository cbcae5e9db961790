# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The one place that decides how a loaded arm is solved (behind :func:`~.statics.solve`).

* **Which kernel.**  Planar arms keep the planar kernel unless a load leaves their plane or
  a warm start has (their 3-D state is followed in 3-D); spatial arms take the bend plane
  of the arm file or of ``bend_plane=``.
* **Cold** (pressurize, then load): the load path from the unloaded shape (``_follow``).
  Its first step goes the whole way: the cold guess (the loads' moment on the unloaded
  shape, the path's Euler predictor) corrected by Newton at full load, taken where it
  passes a continuation step's tests (every step full and contracting,
  ``_follow.THETA_MAX``; at most ``_follow.CORRECTOR_ITER`` of them; the answer within
  ``_follow.PREDICTOR_ERROR`` of the predictor's length from it) and is stable; otherwise
  the path is followed in shorter steps with its stability watched, snapping where it is
  lost.
* **Warm** (``start=``): Newton from the start state (its secant predictor first); taken
  where it reaches from the start as a continuation step's corrector must (its first step
  contracts, no damped step, at most :data:`WARM_ITER` steps) and converges to a stable
  state.  Otherwise the inputs are moved
  from the start's to the new ones along a path (``_follow.InputPath``), which snaps where
  the branch loses its stability; without such a path the state is solved cold.
* Unstable states are returned only with ``allow_unstable=True`` (the nearest equilibrium
  Newton finds, cold from the cold guess or warm from the start, with its index), and
  where stability cannot be assessed: follower loads or a tip moment in 3-D (not
  conservative) and the fixed bend plane (the paper's assumption 4 has no energy).
* ``continuation=False``: Newton alone (a local probe, e.g. finite differences).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import _follow as fw
from ._kernels import layout as kl
from ._kernels.compile import CompiledArm, CompiledLoads, compile_arm, compile_loads
from ._paths import _buffers, _has_width, _scales, _shoot
from .loads import Loads
from .stability import UNASSESSED, UNLOADED, Stability, assess, conservative, count, directions

#: How far Newton may move the cold guess in a direct step, in units of the guess's own
#: length (the Euler predictor of a step over the whole load).  The path's shorter steps
#: allow ``_follow.PREDICTOR_ERROR`` (0.5); a step over the whole load may need more
#: (planar_30mm at 80 kPa under 0.67 N: 0.85, the same branch), and an answer farther away
#: than the predictor itself is on another branch (five of 600 random 3-D scenes,
#: ``bench/load_path.py``: 0.93 to 1.50, where a 400-step ramp ends elsewhere).
DIRECT_REACH = 1.0
#: The first step of a cold load path (fraction of the load) where the direct step is not
#: taken, and of its second try where the first path ends going forward
#: (``_follow.DEAD_END``: measured on stress scenes, a first step of half the load landed
#: on a neighbouring stable branch that ends at 61 %, while 50 fixed steps reach the end).
COLD_FIRST_STEP = 0.5
SHORT_FIRST_STEP = 0.02
#: Newton iterations a warm step may take before its inputs are followed instead.
WARM_ITER = 8
#: A warm step's first evaluation carries the stability tangent, at the start of its
#: Newton run.  Its count is the answer's where that run converged in this many steps
#: (the answer is one Newton step from it, a step that met the tolerance at once: sensor-
#: rate steps); after more, the start was far enough from the answer for a critical point
#: to lie between them, and the answer is counted at itself (one integration more).
#: Measured: planar_30mm at (20, 60) kPa, a warm step of 0.008 N in the tip force in 3
#: iterations from a stable state crossed the sideways bifurcation; its first-evaluation
#: count said 0 where the answer's own count (and a cold solve's) says 1.
WARM_COUNT_ITER = 1
#: The first step of that path (fraction of the way): Newton from the start did not reach,
#: so a critical point may lie close to the start; a long first step once extrapolated a
#: branch shrinking towards a fold onto the branch beyond it (tip 17 mm away, both stable).
WARM_FIRST_STEP = 0.05


#: The predictor extrapolates a secant: it is used for pressure steps up to this fraction
#: of the law's p_max (sensor-rate steps are well below; across larger jumps it could
#: extrapolate onto another equilibrium, where a plain warm start fails and re-solves).
PREDICTOR_STEP = 0.05


def _slope_rows(g, n_u: int, n_p: int):
    """``g`` as rows of floats where it is a finite (n_u, n_p) float array, else None
    (plain floats: these arrays are a few elements, where numpy's per-call cost rules)."""
    if type(g) is not np.ndarray or g.shape != (n_u, n_p):
        return None
    rows = g.tolist()
    return rows if math.isfinite(sum(map(sum, rows))) else None


def predictor(start, p, u, same_loads: bool, p_max: float):
    """The secant predictor ``u + slope @ dp`` of the unknowns at pressures ``p`` [Pa]
    from ``start`` (whose unknowns are ``u``), or None where it does not apply (other
    loads, no finite slope of these sizes, a pressure step beyond :data:`PREDICTOR_STEP`
    of ``p_max``)."""
    if not same_loads:
        return None
    rows = _slope_rows(start.unknowns_slope, len(u), len(p))
    if rows is None:
        return None
    dp = (p - start.pressures).tolist()
    lim = PREDICTOR_STEP * p_max
    if not all(-lim <= x <= lim for x in dp):          # (NaN fails too)
        return None
    return np.array([ui + sum([a * b for a, b in zip(row, dp)])
                     for ui, row in zip(u.tolist(), rows)])


def secant(start, p, u):
    """Broyden's update of the slope d(unknowns)/d(pressures) from ``start`` to ``(p, u)``
    (from zero on the first warm step): the change along the last pressure step is
    matched exactly, the other directions are kept."""
    n_u, n_p = len(u), len(p)
    rows = _slope_rows(start.unknowns_slope, n_u, n_p) or [[0.0] * n_p for _ in range(n_u)]
    dp = (p - start.pressures).tolist()
    dd = sum([x * x for x in dp])
    if dd == 0.0 or not math.isfinite(dd):
        return np.array(rows).reshape(n_u, n_p)
    scaled = [x / dd for x in dp]
    new = []
    for d, row in zip((u - start.shooting_unknowns).tolist(), rows):
        r = d - sum([a * b for a, b in zip(row, dp)])
        new.append([gij + r * sj for gij, sj in zip(row, scaled)])
    return np.array(new)


class Solution(NamedTuple):
    """What the strategy found (``statics`` turns it into an :class:`ArmState`)."""

    status: int | str           # layout.SH_CONVERGED or a reason
    u: np.ndarray | None
    jac: np.ndarray | None
    norm: float
    node: int
    ca: CompiledArm
    cl: CompiledLoads
    out: tuple
    plane: str
    method: str                 # 'shooting' | 'shooting+continuation'
    iterations: int
    evaluations: int
    stability: Stability
    snaps: tuple
    start: str                  # 'cold' | 'warm'
    note: str | None
    warm_kept: bool             # a warm Newton converged on the start's branch


class _Problem:
    """The arm, its kernel choice and the solver settings of one solve."""

    def __init__(self, arm, loads, steps, tol, max_iter, plane, allow_unstable,
                 continuation):
        self.arm, self.loads, self.steps, self.tol, self.max_iter = (arm, loads, steps, tol,
                                                                     max_iter)
        self.plane0 = plane                       # 'planar', 'free' or 'fixed'
        self.allow_unstable, self.continuation = allow_unstable, continuation
        self.width = arm.planar and not arm.planar_only and _has_width(arm)

    def compile(self, loads, three_d: bool):
        """(compiled arm, compiled loads, n_m) of the kernel for ``loads``."""
        ca = compile_arm(self.arm, self.steps, three_d=three_d)
        cl = compile_loads(ca, loads)
        if self.plane0 == 'fixed':
            return ca, cl, 2
        return ca, cl, 3 if (three_d or self.plane0 == 'free') else 1

    def assessable(self, three_d: bool) -> bool:
        in_plane = not three_d and self.plane0 == 'planar' and self.arm.planar_only
        return self.plane0 != 'fixed' and conservative(self.loads, in_plane)

    def monitored(self, three_d: bool) -> bool:
        return (self.continuation and not self.allow_unstable
                and self.assessable(three_d))

    def stability(self, ca, cl, p, u, out, n_m, three_d) -> Stability:
        if self.plane0 == 'fixed':
            return UNASSESSED('the fixed bend plane (the paper\'s assumption 4) has no energy')
        if not self.assessable(three_d):
            return UNASSESSED('follower loads or a tip moment in 3-D are not conservative')
        return assess(ca, cl, self.loads, p, u, out, n_m, self.tol)


def solve_loaded(arm, p, loads, start, steps, tol, max_iter, continuation, plane,
                 allow_unstable, start_usable) -> Solution:
    """Solve a loaded arm (module docstring).  ``plane``: the arm file's or the caller's
    bend plane (``'planar'`` for planar arms); ``start_usable``: ``start`` may seed this
    problem (same arm, converged, unknowns of a known size)."""
    pb = _Problem(arm, loads, steps, tol, max_iter, plane, allow_unstable, continuation)
    ca, cl, _n = pb.compile(loads, False)
    three_d = plane == 'free' or (plane == 'planar' and cl.dropped > 1e-12 and pb.width)
    if (plane == 'planar' and pb.width and start is not None and start_usable
            and start.bend_plane == 'free' and not _in_plane(start)):
        three_d = True                            # a state out of its plane stays 3-D
    if start is not None and start_usable:
        got = _warm(pb, p, start, three_d)
        if got is not None:
            return got
        cold = _cold(pb, p, three_d)
        if cold.status == kl.SH_CONVERGED:
            note = ('branch lost: no stable equilibrium along the way from the start state; '
                    're-solved from the unloaded shape as a cold solve is')
            lost = fw.SnapEvent('inputs', math.nan, start.tip_position, _tip(cold), 'lost',
                                '', -1)
            return cold._replace(start='warm', note=note, snaps=(lost,) + cold.snaps)
        return cold._replace(start='warm')
    return _cold(pb, p, three_d)


def _tip(sol: Solution) -> np.ndarray:
    from ._paths import _view
    return _view(sol.ca, sol.out, 'backbone')[-1].copy()


def _in_plane(state) -> bool:
    """A 3-D state of a planar arm that lies in the arm's plane (to rounding)."""
    y = np.abs(np.asarray(state.backbone)[:, 1]).max()
    return bool(y <= 1e-12 * max(1.0, float(np.abs(state.backbone).max())))


def _planar_unknowns(u: np.ndarray, n_f: int) -> np.ndarray:
    """3-D unknowns of an in-plane state as the planar kernel's (M_y[, F_x, F_z])."""
    out = [float(u[1])]
    if n_f:
        out += [float(u[3]), float(u[5])]
    return np.array(out)


def _start_unknowns(start, n_m, n_f, three_d):
    """The start state's unknowns and Jacobian for this kernel, or None."""
    u, jac = start.shooting_unknowns, start.jacobian
    n_u = n_m + n_f
    if u.shape == (n_u,) and jac.shape == (n_u, n_u) and (
            (start.bend_plane == 'planar') == (not three_d and n_m == 1)):
        return u.copy(), jac.copy(), True
    if three_d and start.bend_plane == 'planar' and n_m == 3:
        if len(u) != 1 + (2 if n_f else 0):
            return None
        return fw.to_three_d(u, n_f), None, False
    if not three_d and n_m == 1 and start.bend_plane == 'free':
        if len(u) != 3 + (3 if n_f else 0):
            return None
        return _planar_unknowns(u, n_f), None, False
    return None


def _warm(pb: _Problem, p, start, three_d) -> Solution | None:
    """Newton from the start, else the path from its inputs (None: solve cold)."""
    ca, cl, n_m = pb.compile(pb.loads, three_d)
    n_u = n_m + cl.n_f
    got = _start_unknowns(start, n_m, cl.n_f, three_d)
    if got is None:
        return None
    u, jac, same = got
    out = _buffers(ca)
    have_j = jac is not None
    if jac is None:
        jac = np.zeros((n_u, n_u))
    start_loads = start.loads if isinstance(start.loads, Loads) else None
    same_loads = start_loads is pb.loads or (start_loads is not None
                                             and start_loads == pb.loads)
    u_pred = predictor(start, p, u, same_loads, pb.arm.law.p_max) if same else None
    it = nfev = 0
    it_ok = 0                   # iterations of the run that converged (from its tangent)
    status = None
    # A warm step is a continuation step: Newton from the start (or its prediction) must
    # reach with full steps, in a few of them; else the inputs are followed along a path.
    warm_iter = min(pb.max_iter, WARM_ITER) if pb.continuation else pb.max_iter
    # Its first evaluation carries the stability tangent (exact Newton from there, then
    # Broyden): the index comes with the step instead of an integration of its own.
    dirs = (directions(ca, n_m, cl.n_f) if have_j and pb.assessable(three_d) else None)
    tgn = None if dirs is None else dirs.tangent
    if u_pred is not None:
        j_pred = jac.copy()
        status, it, nfev, norm, node = _shoot(ca, cl, p, out, u_pred, j_pred, True, 1.0,
                                              n_m, pb.tol, warm_iter, exact_first=tgn is not None,
                                              contract=pb.continuation, full_steps=True,
                                              tgn=tgn)
        if status == kl.SH_CONVERGED:
            u, jac, it_ok = u_pred, j_pred, it
    if status != kl.SH_CONVERGED:
        u1, j1 = u.copy(), jac.copy()
        status, it2, nfev2, norm, node = _shoot(ca, cl, p, out, u1, j1, have_j, 1.0, n_m,
                                                pb.tol, warm_iter,
                                                exact_first=tgn is not None,
                                                contract=pb.continuation, full_steps=True,
                                                tgn=tgn)
        it, nfev = it + it2, nfev + nfev2
        if status == kl.SH_CONVERGED:
            u, jac, it_ok = u1, j1, it2
    plane = _plane(pb, three_d)
    start_index = start.stability_index
    if status == kl.SH_CONVERGED:
        if dirs is not None and it_ok <= WARM_COUNT_ITER:
            stab = count(ca, cl, pb.loads, p, u, out, n_m, pb.tol, 1.0, dirs)
        else:
            stab = pb.stability(ca, cl, p, u, out, n_m, three_d)
            nfev += 1
        if not pb.monitored(three_d) or stab.index == 0:
            return Solution(status, u, jac, norm, node, ca, cl, out, plane, 'shooting', it,
                            nfev, stab, (), 'warm', None, True)
    if not pb.continuation:
        stab = UNASSESSED('no equilibrium') if status != kl.SH_CONVERGED else stab
        return Solution(status, u, jac, norm, node, ca, cl, out, plane, 'shooting', it, nfev,
                        stab, (), 'warm', None, False)
    if pb.monitored(three_d) and start_index != 0:
        return None                               # an unstable start: solve cold
    # The inputs moved from the start's to these along a path, watched.
    start_three_d = start.bend_plane == 'free' and pb.plane0 == 'planar'
    hom = fw.InputPath(pb.compile, start_loads if start_loads is not None else pb.loads,
                       np.asarray(start.pressures, float), pb.loads, p)
    u0 = start.shooting_unknowns.copy()
    path_three_d = three_d or start_three_d
    if path_three_d and start.bend_plane == 'planar' and n_m == 3:
        n_f0 = len(u0) - 1
        u0 = fw.to_three_d(u0, n_f0)
    pt = fw.Point(u0, 0.0, None, start.stability, path_three_d, start.tip_position)
    res = fw.follow(hom, pt, tol=pb.tol, three_d=path_three_d,
                    monitor=pb.monitored(path_three_d), descend_three_d=pb.width,
                    first_step=WARM_FIRST_STEP)
    if res.status != kl.SH_CONVERGED:
        return None
    sol = _finish(pb, p, res, 'warm', it, nfev)
    return sol._replace(method='shooting' if not res.snaps else 'shooting+continuation')


def _plane(pb: _Problem, three_d: bool) -> str:
    if pb.plane0 == 'planar':
        return 'free' if three_d else 'planar'
    return pb.plane0


def _finish(pb: _Problem, p, res: fw.Followed, start: str, it0=0, nfev0=0) -> Solution:
    """A followed path's end as a Solution: its shape integrated into fresh buffers."""
    pt = res.point
    ca, cl, n_m = pb.compile(pb.loads, pt.three_d)
    out = _buffers(ca)
    u = np.array(pt.u, float)
    jac = np.zeros((len(u), len(u)))
    status, it, fe, norm, node = _shoot(ca, cl, p, out, u, jac, False, 1.0, n_m, pb.tol,
                                        pb.max_iter)
    stab = pt.stability
    if stab is None:
        stab = pb.stability(ca, cl, p, u, out, n_m, pt.three_d)
        fe += 1
    return Solution(status, u, jac, norm, node, ca, cl, out, _plane(pb, pt.three_d),
                    'shooting+continuation', it0 + res.iterations + it,
                    nfev0 + res.evaluations + fe, stab, res.snaps, start, None, False)


def _cold(pb: _Problem, p, three_d: bool) -> Solution:
    """Pressurize, then load (module docstring)."""
    ca, cl, n_m = pb.compile(pb.loads, three_d)
    n_u = n_m + cl.n_f
    out = _buffers(ca)
    plane = _plane(pb, three_d)
    if not pb.continuation or pb.allow_unstable:
        u, jac = np.zeros(n_u), np.zeros((n_u, n_u))
        status, it, fe, norm, node = _shoot(ca, cl, p, out, u, jac, False, 1.0, n_m, pb.tol,
                                            pb.max_iter, cold=True)
        if fe == 0:
            status, it, fe, norm, node = _shoot(ca, cl, p, out, u, jac, False, 1.0, n_m,
                                                pb.tol, pb.max_iter)
        if status == kl.SH_CONVERGED or not pb.continuation:
            stab = (pb.stability(ca, cl, p, u, out, n_m, three_d)
                    if status == kl.SH_CONVERGED else UNASSESSED('no equilibrium'))
            return Solution(status, u, jac, norm, node, ca, cl, out, plane, 'shooting', it,
                            fe + 1, stab, (), 'cold', None, False)
    # The direct step: the cold guess, Newton at full load, accepted where it contracts.
    monitor = pb.monitored(three_d)
    direct = _direct(pb, ca, cl, p, out, n_m, n_u, three_d, monitor)
    if direct is not None:
        return direct
    hom = fw.LoadPath(pb.compile, pb.loads, p, None)
    start = fw.Point(np.zeros(n_u), 0.0, None, UNLOADED, three_d,
                     _unloaded_tip(hom, n_u, three_d))
    res = fw.follow(hom, start, tol=pb.tol, three_d=three_d, monitor=monitor,
                    descend_three_d=pb.width, first_step=COLD_FIRST_STEP)
    if isinstance(res.status, str) and res.status.startswith(fw.DEAD_END):
        # Long first steps may have left the start's branch for a neighbouring one that
        # ends: follow again in short steps (once); where that fails too, the first
        # path's end is the report.
        again = fw.follow(hom, start, tol=pb.tol, three_d=three_d, monitor=monitor,
                          descend_three_d=pb.width, first_step=SHORT_FIRST_STEP)
        res = (again if again.status == kl.SH_CONVERGED else res)._replace(
            iterations=res.iterations + again.iterations,
            evaluations=res.evaluations + again.evaluations)
    if res.status != kl.SH_CONVERGED:
        status = res.status
        if isinstance(status, str) and status.startswith(fw.DEAD_END):
            status = 'load_beyond_capacity' + status[len(fw.DEAD_END):]
        return Solution(status, None, None, math.inf, -1, ca, cl, out, plane,
                        'shooting+continuation', res.iterations, res.evaluations,
                        UNASSESSED('no equilibrium'), res.snaps, 'cold', None, False)
    return _finish(pb, p, res, 'cold')


def _cold_guess(ca, cl, p, n_m: int, n_u: int) -> np.ndarray | None:
    """The cold guess (``_kernels.entry.cold_guess``: the loads' moment on the unloaded shape),
    or None where the unloaded shape has no section equilibrium."""
    from ._kernels import entry as en
    from ._paths import _unloaded
    out = _buffers(ca)
    st, _node = _unloaded(ca, p, out, False)
    if st != kl.SH_CONVERGED:
        return None
    u = np.zeros(n_u)
    en.cold_guess(n_m, ca.I, cl.LI, cl.LF, ca.out_offsets, out[0], u)
    return u


def _unloaded_tip(hom, n_u: int, three_d: bool) -> np.ndarray:
    """The tip [m] of the pressurized, unloaded arm: where a load path starts."""
    from ._paths import NO_TANGENT, _evaluate, _view
    sc = hom.scene(0.0, three_d)
    out = _buffers(sc.ca)
    _evaluate(sc.ca, sc.cl, sc.p, out, np.zeros(n_u), sc.alpha, sc.n_m, NO_TANGENT)
    return _view(sc.ca, out, 'backbone')[-1].copy()


def _direct(pb, ca, cl, p, out, n_m, n_u, three_d, monitor) -> Solution | None:
    """The load path in one step (module docstring), or None where it is not taken: from
    the cold guess Newton must reach (its first full step contract, no step damped below
    ``_kernels.newton.LAMBDA_MIN``: ``contract``) and converge, and the answer be stable."""
    guess = _cold_guess(ca, cl, p, n_m, n_u)
    if guess is None:
        return None
    u, jac = guess.copy(), np.zeros((n_u, n_u))
    # An arm solved in its plane alone runs exact Newton to the end: every evaluation, the
    # converged one included, may carry the stability tangent (one column more), and the
    # index comes without an integration of its own.
    dirs = (directions(ca, n_m, cl.n_f)
            if n_m == 1 and ca.arm.planar_only and pb.assessable(three_d) else None)
    # From the guess itself (not the kernel's cold start, which would integrate the
    # unloaded shape a second time).
    status, it, fe, norm, node = _shoot(ca, cl, p, out, u, jac, False, 1.0, n_m, pb.tol,
                                        min(pb.max_iter, fw.CORRECTOR_ITER),
                                        contract=True, finish_plain=n_m >= 2,
                                        tgn=None if dirs is None else dirs.tangent)
    if status != kl.SH_CONVERGED:
        return None
    # The predictor test: Newton may move the predictor (the cold guess, the Euler step
    # from the unloaded unknowns 0) by no more than its length (:data:`DIRECT_REACH`).
    us = _scales(ca, cl, n_m, n_u)[0]
    if (np.linalg.norm((u - guess) / us)
            > DIRECT_REACH * np.linalg.norm(guess / us) + fw.MOVE_FLOOR):
        return None
    if dirs is not None:
        stab = count(ca, cl, pb.loads, p, u, out, n_m, pb.tol, 1.0, dirs)
    else:
        stab = pb.stability(ca, cl, p, u, out, n_m, three_d)
        fe += 1
    if monitor and stab.index != 0:
        return None
    return Solution(status, u, jac, norm, node, ca, cl, out, _plane(pb, three_d), 'shooting',
                    it, fe, stab, (), 'cold', None, False)
