# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Following an equilibrium along a path of inputs, always on a stable branch.

A path is a :class:`Homotopy`: the pressures and loads as functions of a fraction ``t``
from 0 to 1 (the load path of a cold solve: pressurize, then load; a warm start's inputs
to the new ones).  :func:`follow` runs pseudo-arclength continuation on (unknowns, t)
(Keller): an Euler predictor along the path's tangent, a Newton corrector on the exact
Jacobian bordered by the arclength condition, and step control from the corrector's
contraction (Deuflhard: the first simplified Newton correction over the first Newton
correction, ``theta0``, must stay below :data:`THETA_MAX`, the iteration must contract;
the next step grows or shrinks as sqrt(:data:`THETA_GOAL` / theta0)).  Where a step would
pass ``t = 1`` the corrector holds ``t = 1`` instead.

Every accepted point gets its stability index (``stability``).  Where the index rises, a
critical point lies between the last two points: bisection on the arclength brackets it
(:data:`LOCATE_STEPS`), the arm leaves along the critical mode (the smallest singular
vector of the shooting Jacobian there, or of its out-of-plane block where a planar arm
buckles sideways) and descends the energy (``_descent``) to a stable equilibrium, at a
fraction just past the critical one (:data:`SNAP_MARGIN`: past a fold the branch it left
no longer exists there).  That is a snap (:class:`SnapEvent`: a fold where the path turns
back in ``t``, a bifurcation where it goes on); the path then goes on from the new state.
Without a stable state after the descent the inputs exceed what the arm can carry.

Where the steps shrink below :data:`DS_MIN` while the path still goes forward in ``t``
(no fold), and no snap follows, the branch ends where the kernel integrates no further
(a section whose actuators reach the law's strain bounds): :data:`DEAD_END`.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ._descent import descend
from ._kernels import layout as kl
from ._paths import NO_TANGENT, _buffers, _evaluate, _scales, _shoot, _view
from .stability import Stability, assess, out_of_plane_mode

MAX_STEPS = 400
MAX_EVALUATIONS = 3000
MAX_SNAPS = 8
#: Largest first contraction a step may have (Deuflhard's monotonicity test, with his
#: NLEQ margin: 1/2).  The law's region boundaries make the residual only piecewise
#: smooth, so on strongly bent arms theta0 stays near 0.1-0.2 however short the step.
THETA_MAX = 0.5
THETA_GOAL = 0.1            # below it the next step grows (by sqrt(goal / theta0), <= 2)
#: Smallest cosine between consecutive tangents of an accepted step: a step that turns the
#: path by more (26 deg) has left it for another branch close by (near a bifurcation both
#: are within a corrector's reach) and is halved.
COS_TURN = 0.9
#: A step's corrector may move its predictor by at most this fraction of the predicted
#: change of the scaled unknowns (plus :data:`MOVE_FLOOR`): the distance test of
#: predictor-corrector step control.  A 0.5 kPa warm step once crossed the fold of a
#: sideways-fallen branch and landed on the in-plane one 17 mm away with contracting
#: Newton steps and a tangent turned by 2 deg only; its corrector moved 100 x the change
#: the predictor expected.
PREDICTOR_ERROR = 0.5
MOVE_FLOOR = 1e-6
#: A path's first step after a snap, as a fraction of what is left of it.
AFTER_SNAP = 0.1
CORRECTOR_ITER = 8
DS_MIN = 1e-5               # shortest step (arclength in scaled unknowns and t)
LOCATE_STEPS = 8            # bisections of a bracket around a critical point
#: A located bracket is a critical point of the followed branch only where its ends lie
#: on one continuous branch: their distance in (scaled unknowns, t) at most this many
#: times the bracket's arclength.  A long step whose corrector lands on another branch
#: (an unstable one of an imperfect bifurcation next to it) also raises the index, but
#: its bisection ends at a pair a finite distance apart however short the bracket; that
#: step is halved instead (measured: two random 3-D scenes of ``bench/load_path.py`` that
#: snapped the wrong way from a first step of half the load).  So is a bracket whose
#: bisection finds a step the corrector cannot take.
CONTINUOUS = 10.0
#: Fraction of the path past a critical point at which the snap is taken: past a fold the
#: followed branch has ended there (its stable and unstable halves met and vanished).
SNAP_MARGIN = 2e-3
_DT = 1e-6                  # finite-difference step in t for dr/dt
#: Scaled residual [N] from which the kernel's Newton (line search, Broyden updates from
#: the corrector's exact Jacobian) finishes a corrector at fixed t, in at most FINISH_ITER.
FINISH = 1e-6
FINISH_ITER = 8


@dataclass(frozen=True)
class SnapEvent:
    """One snap: where the followed branch lost its stability and where the arm went.

    ``path``: which inputs moved (``'load'``: a cold solve's load at its pressures,
    ``'inputs'``: a warm start's inputs towards the new ones); ``fraction``: how far along
    (0-1) the branch became critical; ``tip_before`` / ``tip_after`` [m]: the tip on the
    last stable state and on the state it snapped to; ``kind``: ``'fold'`` (the branch
    turned back: a limit point) or ``'bifurcation'`` (it went on, unstable);
    ``mode``: ``'in-plane'``, ``'out-of-plane'`` (a planar arm buckling sideways) or
    ``'3-D'``; ``index``: the stability index past the critical point.  A warm start
    whose branch could not be followed to the new inputs at all, so that the state was
    solved cold, has ``kind`` ``'lost'`` (``fraction`` NaN, ``mode`` '', ``index`` -1).
    """

    path: str
    fraction: float
    tip_before: np.ndarray
    tip_after: np.ndarray
    kind: str
    mode: str
    index: int


class Scene(NamedTuple):
    """One kernel's problem at one point of a path: the compiled load case ``cl`` (of
    ``loads``) acts scaled by ``alpha``."""

    ca: object
    cl: object
    p: np.ndarray
    alpha: float
    n_m: int
    loads: object


class Homotopy:
    """Inputs along ``t`` in [0, 1].  ``scene(t, three_d)`` gives the compiled problem
    (``three_d``: a planar arm in the 3-D kernel); ``loads_at(t)`` the loads."""

    name = 'load'

    def scene(self, t: float, three_d: bool) -> Scene:  # pragma: no cover - abstract
        raise NotImplementedError

    def loads_at(self, t: float):  # pragma: no cover - abstract
        raise NotImplementedError


class LoadPath(Homotopy):
    """Pressures held, the load raised: ``alpha = t`` on one compiled load case."""

    name = 'load'

    def __init__(self, compile_scene: Callable, loads, p, fixed_three_d: bool | None):
        self._compile, self.loads, self.p = compile_scene, loads, p
        self.fixed = fixed_three_d

    def scene(self, t, three_d):
        ca, cl, n_m = self._compile(self.loads, three_d)
        return Scene(ca, cl, self.p, float(t), n_m, self.loads)

    def loads_at(self, t):
        return self.loads.scaled(t)


class InputPath(Homotopy):
    """From one set of inputs (pressures, loads) to another, linearly."""

    name = 'inputs'

    def __init__(self, compile_scene, loads0, p0, loads1, p1):
        from .loads import interpolate_loads
        self._compile, self._interp = compile_scene, interpolate_loads
        self.loads0, self.loads1, self.p0, self.p1 = loads0, loads1, p0, p1

    def loads_at(self, t):
        return self._interp(self.loads0, self.loads1, t)

    def scene(self, t, three_d):
        loads = self.loads_at(t)
        ca, cl, n_m = self._compile(loads, three_d)
        return Scene(ca, cl, self.p0 + t * (self.p1 - self.p0), 1.0, n_m, loads)


class Point(NamedTuple):
    """A solved point of a path: unknowns (physical), fraction, scaled Jacobian, the
    stability there, the kernel (3-D or not), the tip [m]."""

    u: np.ndarray
    t: float
    jac: np.ndarray | None
    stability: Stability | None
    three_d: bool
    tip: np.ndarray


class Followed(NamedTuple):
    """Outcome of :func:`follow`: status (``_kernels.layout.SH_*`` or a reason), the last point,
    the fraction reached, the snaps, iterations and integrations spent."""

    status: object
    point: Point
    reached: float
    snaps: tuple
    iterations: int
    evaluations: int


def to_three_d(u: np.ndarray, n_f: int) -> np.ndarray:
    """Planar unknowns (M_y[, F_x, F_z]) as the 3-D kernel's (M_x, M_y, M_z[, F])."""
    out = [0.0, float(u[0]), 0.0]
    if n_f:
        out += [float(u[1]), 0.0, float(u[2])]
    return np.array(out)


class _Counter:
    def __init__(self):
        self.nfev = 0
        self.iters = 0


def _eval(sc: Scene, out, x, uscale, jacobian=True):
    """(scaled residual, scaled Jacobian or None) at scaled unknowns ``x``, or None."""
    ok, r, jac, _norm, _node = _evaluate(sc.ca, sc.cl, sc.p, out, x * uscale, sc.alpha,
                                         sc.n_m, None if jacobian else NO_TANGENT)
    if not ok or not np.isfinite(r).all():
        return None
    return r, jac


def _solve(a, b):
    try:
        x = np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return None
    return x if np.isfinite(x).all() else None


def _newton(resid, y, jac_of, tol, cnt):
    """Newton with Deuflhard's contraction test; ``resid(y) -> (F, J) or None``.  Returns
    (y, F, J, theta0) or (None, theta0) on a rejected step."""
    got = resid(y)
    cnt.nfev += 1
    if got is None:
        return None, math.inf
    f, jm = got
    if np.abs(f[:jac_of]).max() <= tol and len(f) == jac_of:
        return (y, f, jm, 0.0)
    dy = _solve(jm, -f)
    if dy is None:
        return None, math.inf
    theta0 = math.inf
    for k in range(CORRECTOR_ITER):
        y1 = y + dy
        got = resid(y1)
        cnt.nfev += 1
        cnt.iters += 1
        if got is None:
            return None, math.inf
        f1, j1 = got
        if k == 0:
            simp = _solve(jm, -f1)
            theta0 = (float(np.linalg.norm(simp)) / max(float(np.linalg.norm(dy)), 1e-300)
                      if simp is not None else math.inf)
            if theta0 > THETA_MAX:
                return None, theta0
        if np.abs(f1[:jac_of]).max() <= tol and np.abs(f1[jac_of:]).max(initial=0.0) <= tol:
            return (y1, f1, j1, theta0)
        dy1 = _solve(j1, -f1)
        if dy1 is None or np.linalg.norm(dy1) >= np.linalg.norm(dy):
            return None, theta0
        y, f, jm, dy = y1, f1, j1, dy1
    return None, theta0


def _dr_dt(hom, t, three_d, x, uscale, r0, cnt):
    """d(scaled residual)/dt by a one-sided difference (one plain integration): forward,
    backward within a step of the path's end (past t = 1 an input path's loads would
    extrapolate, and a cable's tension there is negative: no load at all)."""
    h = _DT if t + _DT <= 1.0 else -_DT
    sc = hom.scene(t + h, three_d)
    out = _buffers(sc.ca)
    got = _eval(sc, out, x, uscale, jacobian=False)
    cnt.nfev += 1
    if got is None:
        return None
    return (got[0] - r0) / h


def _tangent(jac, gt, prev=None):
    """The path's unit tangent (scaled unknowns, t): the null vector of [J, dr/dt],
    oriented along ``prev`` (else towards growing t)."""
    m = np.hstack([jac, gt[:, None]])
    try:
        _u, _s, vt = np.linalg.svd(m)
    except np.linalg.LinAlgError:
        return None
    tau = vt[-1]
    ref = prev if prev is not None else np.eye(len(tau))[-1]
    if float(tau @ ref) < 0.0:
        tau = -tau
    return tau


class _Path:
    """The state of one continuation (a scene per point, its scales)."""

    def __init__(self, hom, three_d, tol, monitor, cnt):
        self.hom, self.three_d, self.tol, self.monitor, self.cnt = (hom, three_d, tol,
                                                                    monitor, cnt)

    def scene(self, t):
        return self.hom.scene(t, self.three_d)

    def scales(self, sc):
        return _scales(sc.ca, sc.cl, sc.n_m, sc.n_m + sc.cl.n_f)[0]

    def natural(self, x_pred, t, uscale):
        """Corrector at fixed ``t`` from ``x_pred``: (x, J, theta0) or (None, theta0)."""
        sc = self.scene(t)
        out = _buffers(sc.ca)

        def resid(y):
            return _eval(sc, out, y, uscale)
        got = _newton(resid, x_pred, len(x_pred), max(self.tol, FINISH), self.cnt)
        if got[0] is None:
            return None, got[1]
        fin = self.finish(got[0], t, got[2], uscale)
        return (None, got[3]) if fin is None else ((fin[0], fin[1], got[3]), None)

    def finish(self, x, t, jac, uscale):
        """The last digits at fixed ``t`` by the kernel's Newton (its line search steps
        over the law's kinks, where the corrector's full steps can stall): (x, J) or None."""
        sc = self.scene(t)
        u = x * uscale
        if self.tol >= FINISH:
            return x, jac
        out = _buffers(sc.ca)
        j = jac.copy()
        status, it, fe, _norm, _node = _shoot(sc.ca, sc.cl, sc.p, out, u, j, True, sc.alpha,
                                              sc.n_m, self.tol, FINISH_ITER)
        self.cnt.nfev += fe
        self.cnt.iters += it
        if status != kl.SH_CONVERGED:
            return None
        return u / uscale, j

    def arclength(self, x0, t0, tau, ds, uscale):
        """Pseudo-arclength corrector from the predictor ``(x0, t0) + ds tau``."""
        n = len(x0)
        y0 = np.append(x0, t0) + ds * tau
        sc0 = self.scene(y0[-1])
        out = _buffers(sc0.ca)
        got = _eval(sc0, out, y0[:n], uscale)
        self.cnt.nfev += 1
        if got is None:
            return None, math.inf
        gt = _dr_dt(self.hom, y0[-1], self.three_d, y0[:n], uscale, got[0], self.cnt)
        if gt is None:
            return None, math.inf
        anchor = np.append(x0, t0)

        def resid(y):
            # dr/dt is taken afresh at every iterate: it depends on the shape (the loads'
            # moment about the base), and a frozen one left the corrector linear.
            sc = self.scene(y[-1])
            o = out if sc.ca is sc0.ca else _buffers(sc.ca)
            g = _eval(sc, o, y[:n], uscale)
            if g is None:
                return None
            r, jac = g
            gy = _dr_dt(self.hom, y[-1], self.three_d, y[:n], uscale, r, self.cnt)
            if gy is None:
                return None
            f = np.append(r, float(tau @ (y - anchor)) - ds)
            jm = np.vstack([np.hstack([jac, gy[:, None]]), tau])
            return f, jm
        res = _newton(resid, y0, n, max(self.tol, FINISH), self.cnt)
        if res[0] is None:
            return None, res[1]
        y, _f, jm, theta0 = res
        fin = self.finish(y[:n], y[-1], jm[:n, :n], uscale)
        if fin is None:
            return None, theta0
        return (fin[0], y[-1], fin[1], jm[:n, n], theta0), None

    def point(self, x, t, jac, uscale) -> Point:
        """A solved point with its stability (where the path is monitored) and tip."""
        sc = self.scene(t)
        out = _buffers(sc.ca)
        u = x * uscale
        stab = None
        if self.monitor:
            stab = assess(sc.ca, sc.cl, sc.loads, sc.p, u, out, sc.n_m,
                          self.tol, sc.alpha)
            self.cnt.nfev += 1
        else:
            _evaluate(sc.ca, sc.cl, sc.p, out, u, sc.alpha, sc.n_m, NO_TANGENT)
            self.cnt.nfev += 1
        tip = _view(sc.ca, out, 'backbone')[-1].copy()
        return Point(u, t, jac, stab, self.three_d, tip)


def _index(pt: Point) -> float:
    """The index of a point for the monitor (unassessed or unresolved: infinite)."""
    s = pt.stability
    if s is None:
        return 0.0
    return math.inf if s.index is None else float(s.index)


def follow(hom: Homotopy, start: Point, *, tol: float, three_d: bool, monitor: bool,
           stop: float = 1.0, descend_three_d: bool = False,
           first_step: float | None = None) -> Followed:
    """Follow the equilibrium of ``start`` (at ``start.t``) along ``hom`` to ``stop``
    (module docstring).  ``monitor``: track the stability and snap where it is lost;
    ``descend_three_d``: a planar arm's snaps descend in the 3-D kernel (it can fall out
    of its plane); ``first_step``: the first step's length in ``t`` (default: to
    ``stop``)."""
    cnt = _Counter()
    path = _Path(hom, three_d, tol, monitor, cnt)
    snaps: list = []
    cur = start
    sc = path.scene(cur.t)
    uscale = path.scales(sc)
    x = cur.u / uscale
    tau: np.ndarray | None = None
    ds: Any = None                      # the step length, once a tangent gives one
    reached = cur.t
    for _step in range(MAX_STEPS):
        if cur.t >= stop:
            return Followed(kl.SH_CONVERGED, cur, cur.t, tuple(snaps), cnt.iters, cnt.nfev)
        if cnt.nfev > MAX_EVALUATIONS:
            return Followed(f'iteration_limit (evaluation budget {MAX_EVALUATIONS} spent at '
                            f'{100 * reached:.1f} % of the path)', cur, reached, tuple(snaps),
                            cnt.iters, cnt.nfev)
        if tau is None:
            sc = path.scene(cur.t)
            uscale = path.scales(sc)
            x = cur.u / uscale
            out = _buffers(sc.ca)
            got = _eval(sc, out, x, uscale)
            cnt.nfev += 1
            if got is None:
                return Followed(kl.SH_LOCAL_FAIL, cur, reached, tuple(snaps), cnt.iters,
                                cnt.nfev)
            gt = _dr_dt(hom, cur.t, path.three_d, x, uscale, got[0], cnt)
            tau = None if gt is None else _tangent(got[1], gt)
            if tau is None:
                return Followed(kl.SH_SINGULAR, cur, reached, tuple(snaps), cnt.iters,
                                cnt.nfev)
            if ds is None:
                span = (stop - cur.t) if first_step is None else first_step
                ds = span / max(tau[-1], 1e-12)
                first_step = AFTER_SNAP * (stop - cur.t)
        t_pred = cur.t + ds * tau[-1]
        if tau[-1] > 0.0 and t_pred >= stop:
            frac = (stop - cur.t) / tau[-1]
            x_pred = x + frac * tau[:-1]
            got, theta = path.natural(x_pred, stop, uscale)
            new = None
            if got is not None:                   # its tangent, for the turning test
                sc1 = path.scene(stop)
                r1 = _eval(sc1, _buffers(sc1.ca), got[0], uscale)
                cnt.nfev += 1
                gt1 = None if r1 is None else _dr_dt(hom, stop, path.three_d, got[0], uscale,
                                                     r1[0], cnt)
                new = (got[0], stop, got[1], gt1, got[2])
        else:
            x_pred = x + ds * tau[:-1]
            got, theta = path.arclength(x, cur.t, tau, ds, uscale)
            new = None if got is None else got
        tau1: Any = None
        if new is not None:
            # The corrector may move the predictor by a fraction of the predicted change
            # only: a step that needs more has left the path's reach (across a fold, onto
            # another branch close by) and is halved.
            moved = float(np.linalg.norm(new[0] - x_pred))
            if moved > PREDICTOR_ERROR * float(np.linalg.norm(x_pred - x)) + MOVE_FLOOR:
                new, theta = None, THETA_MAX
        if new is not None and new[3] is not None:
            tau1 = _tangent(new[2], new[3], tau)
            if tau1 is None or float(tau1 @ tau) < COS_TURN:
                new, theta = None, THETA_MAX      # turned onto another branch: halve
        if new is None:
            ds *= max(0.25, min(0.5, 0.5 * math.sqrt(THETA_MAX / max(theta, 1e-12))))
            if ds < DS_MIN:
                forward = tau is not None and tau[-1] > 0.0
                if not monitor:
                    return (_dead_end(cur, reached, snaps, cnt) if forward
                            else _capacity(cur, reached, snaps, cnt))
                got = _snap_at(path, cur, cur, 'fold', cur.t, stop, descend_three_d)
                if isinstance(got, str):
                    return (_dead_end(cur, reached, snaps, cnt) if forward else
                            Followed(got, cur, reached, tuple(snaps), cnt.iters, cnt.nfev))
                event, cur = got
                snaps.append(event)
                reached = max(reached, cur.t)
                path.three_d = cur.three_d
                tau, ds = None, None
            continue
        x1, t1, j1, gt1, theta0 = new
        pt = path.point(x1, t1, j1, uscale)
        if not (monitor and _index(pt) > _index(cur)) and t1 >= stop:
            return Followed(kl.SH_CONVERGED, pt, t1, tuple(snaps), cnt.iters, cnt.nfev)
        if monitor and _index(pt) > _index(cur):
            got = _snap(path, cur, x, tau, ds, pt, x1, t1, uscale, stop, descend_three_d)
            if got is None:                       # not one branch: a shorter step
                ds *= 0.5
                if ds >= DS_MIN:
                    continue
                got = _snap_at(path, cur, cur, 'fold', cur.t, stop, descend_three_d)
            if isinstance(got, str):
                return Followed(got, cur, reached, tuple(snaps), cnt.iters, cnt.nfev)
            event, cur = got
            snaps.append(event)
            if len(snaps) > MAX_SNAPS:
                return Followed(f'iteration_limit ({MAX_SNAPS} snaps along the path)', cur,
                                reached, tuple(snaps), cnt.iters, cnt.nfev)
            reached = max(reached, cur.t)
            path.three_d = cur.three_d
            tau, ds = None, None
            continue
        cur, x = pt, x1
        reached = max(reached, t1)
        if not monitor and tau1[-1] < 0.0:       # past a fold, unwatched: the capacity
            return _capacity(cur, reached, snaps, cnt)
        tau = tau1
        ds *= min(2.0, max(1.0, math.sqrt(THETA_GOAL / max(theta0, 1e-12))))
    return Followed(f'iteration_limit ({MAX_STEPS} continuation steps)', cur, reached,
                    tuple(snaps), cnt.iters, cnt.nfev)


#: The status prefix of a path that ended going forward (no fold) where no step goes on:
#: the branch it followed ends at the edge of what the kernel integrates.  A path that
#: started with long steps may have left the branch of its start for a neighbouring one
#: there (``_strategy`` follows again with short ones).
DEAD_END = 'dead_end'


def _dead_end(cur, reached, snaps, cnt):
    return Followed(f'{DEAD_END} (the followed branch ends at {100 * reached:.1f} % of the '
                    'path, going forward, where the kernel integrates no further step)', cur,
                    reached, tuple(snaps), cnt.iters, cnt.nfev)


def _capacity(cur, reached, snaps, cnt):
    return Followed(f'load_beyond_capacity (equilibrium followed to {100 * reached:.1f} % '
                    'of the path)', cur, reached, tuple(snaps), cnt.iters, cnt.nfev)


def _snap(path, a: Point, xa, tau, ds, b: Point, xb, tb, uscale, stop, descend_three_d):
    """Bracket the critical point between ``a`` (stable) and ``b``, then descend to a
    stable state past it.  Returns (SnapEvent, Point), a failure reason, or None where
    the bracket's ends are not on one branch (:data:`CONTINUOUS`: halve the step)."""
    lo, hi = 0.0, float(tau @ (np.append(xb, tb) - np.append(xa, a.t)))
    p_lo, p_hi = a, b
    tau_lo, tau_hi = tau, None
    for _ in range(LOCATE_STEPS):
        mid = 0.5 * (lo + hi)
        got, _theta = path.arclength(xa, a.t, tau, mid, uscale)
        if got is None:                 # a step the corrector cannot take: too long
            return None
        xm, tm, jm, gtm, _t0 = got
        pm = path.point(xm, tm, jm, uscale)
        tau_m = _tangent(jm, gtm, tau)
        if _index(pm) <= _index(a):
            lo, p_lo, tau_lo = mid, pm, tau_m
        else:
            hi, p_hi, tau_hi = mid, pm, tau_m
    gap = float(np.linalg.norm(np.append(p_hi.u / uscale, p_hi.t)
                               - np.append(p_lo.u / uscale, p_lo.t)))
    if gap > CONTINUOUS * (hi - lo) + MOVE_FLOOR:
        return None
    turned = tau_hi is not None and tau_lo is not None and tau_hi[-1] * tau_lo[-1] < 0.0
    kind = 'fold' if turned or p_hi.t < p_lo.t else 'bifurcation'
    return _snap_at(path, p_lo, p_hi, kind, max(p_lo.t, p_hi.t), stop, descend_three_d)


def _snap_at(path, p_lo: Point, p_hi: Point, kind: str, t_crit: float, stop: float,
             descend_three_d: bool):
    """Descend from the last stable point ``p_lo`` along the critical mode at ``p_hi``,
    just past ``t_crit``.  Returns (SnapEvent, Point) or a failure reason."""
    uscale = path.scales(path.scene(p_hi.t))
    t_d = min(stop, t_crit + SNAP_MARGIN)
    three_d = path.three_d or descend_three_d
    mode_name, v = _mode(path, p_hi, uscale, three_d)
    sc = path.hom.scene(t_d, three_d)
    u0 = p_lo.u if three_d == p_lo.three_d else to_three_d(p_lo.u, len(p_lo.u) - 1)
    out = _buffers(sc.ca)
    us = _scales(sc.ca, sc.cl, sc.n_m, len(u0))[0]
    best = None
    for sign in (1.0, -1.0):
        d = descend(sc.ca, sc.cl, sc.p, out, u0.copy(), sc.alpha, sc.n_m, sign * v / us,
                    path.tol)
        path.cnt.nfev += d.evaluations
        if d.status != kl.SH_CONVERGED:
            continue
        stab = None
        if path.monitor:
            stab = assess(sc.ca, sc.cl, sc.loads, sc.p, d.u, out, sc.n_m,
                          path.tol, sc.alpha)
            path.cnt.nfev += 1
            if stab.index != 0:
                continue
        else:
            _evaluate(sc.ca, sc.cl, sc.p, out, d.u, sc.alpha, sc.n_m, NO_TANGENT)
        tip = _view(sc.ca, out, 'backbone')[-1].copy()
        best = Point(d.u, t_d, d.jac, stab, three_d, tip)
        break
    if best is None:
        return (f'load_beyond_capacity (no stable equilibrium after the branch became '
                f'critical at {100 * t_crit:.1f} % of the path)')
    index = _index(p_hi)
    event = SnapEvent(path.hom.name, float(t_crit), p_lo.tip, best.tip, kind, mode_name,
                      int(index) if math.isfinite(index) else -1)
    return event, best


def _mode(path, pt: Point, uscale, three_d: bool):
    """The critical mode at ``pt`` (physical units) in the unknowns of the kernel the
    descent runs in (``three_d``): ('in-plane' | 'out-of-plane' | '3-D', vector), its
    sign by one convention (:func:`_signed`)."""
    name, v = _mode_unsigned(path, pt, uscale, three_d)
    return name, _signed(v, uscale)


def _signed(v: np.ndarray, uscale) -> np.ndarray:
    """``v`` with its largest scaled component positive.  At a symmetric bifurcation (a
    planar arm falling out of its plane) either side is an answer; the descent tries
    ``+v`` first, so that every path to one bifurcation (a cold load path, a ramp, a warm
    step) falls to the same side instead of to the side an eigenvector's arbitrary sign
    gives."""
    us = np.asarray(uscale, float)
    if len(us) != len(v):                 # a planar path's mode in the 3-D unknowns
        us = np.ones(len(v))
    k = int(np.argmax(np.abs(v / us)))
    return -v if v[k] < 0.0 else v


def _mode_unsigned(path, pt: Point, uscale, three_d: bool):
    sc = path.scene(pt.t)
    jac = pt.jac
    if jac is None:
        got = _eval(sc, _buffers(sc.ca), pt.u / uscale, uscale)
        path.cnt.nfev += 1
        if got is None:
            return 'in-plane' if sc.n_m == 1 else '3-D', np.zeros(len(pt.u))
        jac = got[1]
    _u, _s, vt = np.linalg.svd(jac)
    v = vt[-1] * uscale
    if path.three_d or sc.n_m != 1:
        return ('3-D' if sc.n_m == 3 else 'in-plane'), v
    stab = pt.stability
    n_f = sc.cl.n_f
    if three_d and stab is not None and (stab.out_of_plane or 0) > 0:
        w = out_of_plane_mode(sc.ca, sc.cl, sc.loads, sc.p, pt.u,
                              _buffers(sc.ca), path.tol, sc.alpha)
        if w is not None:
            return 'out-of-plane', np.concatenate([w, np.zeros(3 if n_f else 0)])
    return 'in-plane', (to_three_d(v, n_f) if three_d else v)
