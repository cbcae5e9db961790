# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Design analysis of Section 5: loaded workspaces, tip paths, load capacity along the reach.

Loads called *opposing* pull perpendicular to the tip, against the bend (a follower load in
the tip plate frame, -x for an arm bent toward +x); *assisting* loads pull with it.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.integrate import trapezoid
from scipy.spatial import ConvexHull, Delaunay, QhullError

from ._check import integer
from ._types import Pressures
from .batch import batch_solve
from .design import Arm
from .errors import InputError
from .loads import Loads
from .result import ArmState
from .statics import solve, solve_sequence

__all__ = ['random_pressures', 'Workspace', 'workspace', 'region_area', 'pressure_tip_path',
           'inextensible_tip', 'follower_load', 'Capacity', 'capacity', 'ReachCapacity',
           'reach_capacity']


def random_pressures(arm: Arm, n: int, seed: int = 0, p_max: float | None = None,
                     mode: str = 'auto') -> np.ndarray:
    """(n, n_channels) random pressures [Pa] on [0, p_max].

    ``mode='one_side'``: per segment one random channel gets a random pressure, the others
    none (reaches the planar workspace edges); ``'adjacent_pair'``: per segment two
    neighbouring channels (in actuator order) get random pressures, which sweeps every bend
    direction of a spatial ring; ``'all'``: every channel independently; ``'auto'``:
    ``one_side`` for planar arms, ``adjacent_pair`` for spatial ones.
    """
    rng = np.random.default_rng(seed)
    p_max = arm.law.p_max if p_max is None else p_max
    if mode == 'auto':
        mode = 'one_side' if arm.planar else 'adjacent_pair'
    if mode == 'all':
        return rng.uniform(0.0, p_max, (n, len(arm.channels)))
    if mode not in ('one_side', 'adjacent_pair'):
        raise InputError(f"mode={mode!r}; allowed: ['auto', 'one_side', 'adjacent_pair', "
                         "'all']")
    out = np.zeros((n, len(arm.channels)))
    rows = np.arange(n)
    for seg in arm.segments:
        chans = list(dict.fromkeys(arm.channels.index(a.channel) for a in seg.actuators))
        pick = rng.integers(0, len(chans), n)
        out[rows, np.asarray(chans)[pick]] = rng.uniform(0.0, p_max, n)
        if mode == 'adjacent_pair':
            nxt = np.asarray(chans)[(pick + 1) % len(chans)]
            out[rows, nxt] = rng.uniform(0.0, p_max, n)
    return out


def region_area(points: np.ndarray, alpha: float) -> tuple[float, np.ndarray]:
    """Area [m^2] of the alpha shape of 2-D points (Delaunay triangles whose circumradius
    is below ``alpha`` [m]) and its boundary edges (k, 2, 2)."""
    pts = np.asarray(points, float)
    tri = Delaunay(pts)
    a, b, c = (pts[tri.simplices[:, i]] for i in range(3))
    la, lb, lc = (np.linalg.norm(x - y, axis=1) for x, y in ((b, c), (a, c), (a, b)))
    u, v = b - a, c - a
    area = 0.5 * np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])
    with np.errstate(divide='ignore', invalid='ignore'):
        circ = la * lb * lc / (4.0 * area)
    keep = (area > 0) & (circ < alpha)
    edges: dict = {}
    for s in tri.simplices[keep]:
        for e in ((s[0], s[1]), (s[1], s[2]), (s[2], s[0])):
            key = tuple(sorted(e))
            edges[key] = edges.get(key, 0) + 1
    boundary = np.array([[pts[i], pts[j]] for (i, j), k in edges.items() if k == 1])
    return float(area[keep].sum()), boundary.reshape(-1, 2, 2)


@dataclass(frozen=True)
class Workspace:
    """Tip positions [m] of random actuations, and the reachable region's size."""

    tips: np.ndarray
    converged: np.ndarray
    hull_area: float        # m^2, convex hull of the tips in the bend plane
    region_area: float      # m^2, alpha shape (the non-convex region)
    boundary: np.ndarray    # (k, 2, 2) alpha-shape boundary edges, plane coordinates [m]


def workspace(arm: Arm, n: int = 10000, seed: int = 0, loads: Loads | None = None,
              processes: int | None = 1, alpha: float | None = None, **kw) -> Workspace:
    """Unloaded (or loaded) workspace by random pressures (Fig. 12: 10,000 sets)."""
    n = integer(n, 'n (pressure sets)', lo=1, hi=10 ** 8)
    seed = integer(seed, 'seed', lo=0, hi=2 ** 63 - 1)
    res = batch_solve(arm, random_pressures(arm, n, seed), loads, processes=processes,
                      warm=False, **kw)
    tips = res.tip_positions[res.converged]
    plane = tips[:, [0, 2]] if arm.planar else tips[:, :2]
    hull, area, edges = 0.0, 0.0, np.zeros((0, 2, 2))
    try:                     # fewer than 3 distinct tips, or all on a line: no area
        hull = ConvexHull(plane).volume if len(plane) > 2 else 0.0
        if len(plane) > 3:
            area, edges = region_area(plane, alpha or 0.05 * arm.length)
    except QhullError:
        pass
    return Workspace(res.tip_positions, res.converged, float(hull), area, edges)


def _planar_only(arm: Arm, what: str):
    if not arm.planar:
        raise InputError(f'{what} is a planar analysis (Section 5: loads in the x-z bend '
                         f'plane); arm {arm.name!r} is spatial')


def _channel_of(arm: Arm, channel) -> str:
    if channel not in arm.channels:
        raise InputError(f'channel={channel!r}; arm {arm.name!r} has channels '
                         f'{list(arm.channels)}')
    return channel


def pressure_tip_path(arm: Arm, channel: str, n: int = 41, loads: Loads | None = None,
                      p_max: float | None = None) -> list:
    """States along a pressure sweep 0..p_max of one channel (warm-started, Fig. 11a/b)."""
    _channel_of(arm, channel)
    n = integer(n, 'n (sweep points)', lo=2, hi=100000)
    p_max = arm.law.p_max if p_max is None else p_max
    return solve_sequence(arm, [{channel: p} for p in np.linspace(0.0, p_max, n)], loads)


def inextensible_tip(state: ArmState) -> np.ndarray:
    """Tip [m] of a planar shape rebuilt with its base curvature but no stretch (Fig. 11a)."""
    s, k = state.s, state.base_curvature
    th = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(s) * (k[1:] + k[:-1]))])
    x = trapezoid(np.sin(th), s)
    z = trapezoid(np.cos(th), s)
    return np.array([x, 0.0, z])


def follower_load(magnitude: float, opposing: bool = True, bend_sign: float = 1.0) -> Loads:
    """A tip load perpendicular to the tip plate, against (or with) a bend toward ``bend_sign``
    x (+1: the arm bends toward +x)."""
    f = -magnitude * bend_sign if opposing else magnitude * bend_sign
    return Loads(tip_force_local=(f, 0.0, 0.0))


class Capacity(NamedTuple):
    """What a load ramp found.

    ``branch_capacity`` [N]: the paper's load capacity (Section 5, Fig. 11d): the largest
    load the branch followed from zero carries before it ends, bracketed to ``tol``.
    ``end``: how it ends: the kind of the snap past it (``'fold'``, ``'bifurcation'``:
    the branch loses its stability, assessed for conservative loads, ``state.stability``;
    ``'lost'``: no equilibrium next to it, the arm re-solved from its unloaded shape), or
    ``'none'`` where no equilibrium was found past it at all (``load_beyond_capacity``), or
    ``'f_max'`` (it carried the whole ramp).  ``states``: the states along the branch;
    ``after``: the state the arm goes to just past the end (None for ``'none'`` and
    ``'f_max'``).
    """

    branch_capacity: float
    end: str
    states: list
    after: object = None


def _on_branch(st) -> bool:
    return bool(st.converged) and not st.snapped and st.stable is not False


def capacity(arm: Arm, pressures: Pressures, load_of: Callable[[float], Loads],
             f_max: float = 20.0, n: int = 40, tol: float = 1e-3) -> Capacity:
    """Largest load magnitude [N] the branch followed from zero load carries
    (:class:`Capacity`).

    ``load_of(f) -> Loads``.  Warm steps of ``f_max / n`` (each one a continuation step,
    ``solve(..., start=)``) find the first that leaves the branch (no equilibrium, or a
    snap), then bisection with warm steps from the last state on it brackets the end to
    ``tol`` [N].
    """
    states, prev, lo = [], None, 0.0
    hi = after = None
    for f in np.linspace(0.0, f_max, n + 1):
        st = solve(arm, pressures, load_of(f), start=prev)
        if not _on_branch(st):
            hi = f
            after = st if st.converged else None
            break
        states.append(st)
        prev, lo = st, f
    if hi is None:
        return Capacity(f_max, 'f_max', states)
    end = after.snaps[-1].kind if after is not None and after.snaps else 'none'
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        st = solve(arm, pressures, load_of(mid), start=prev)
        if _on_branch(st):
            states.append(st)
            prev, lo = st, mid
        else:
            hi = mid
            if st.converged and st.snaps:
                end, after = st.snaps[-1].kind, st
    return Capacity(lo, end, states, after)


@dataclass(frozen=True)
class ReachCapacity:
    """Fig. 11d: opposing load held at each point of the tip path at full pressure.

    ``s`` [m]: arc length along the tip path measured outward from its end nearest the
    centerline (x = 0); ``load`` [N]: the load that holds the tip there (the most it can
    resist at that point); ``tips`` the path; ``capacity`` the bracketed branch capacity
    (:class:`Capacity`; ``end`` how the branch ends).
    """

    s: np.ndarray
    load: np.ndarray
    tips: np.ndarray
    capacity: float
    end: str = 'none'

    def reach_for(self, load: float) -> float:
        """Largest S [m] at which at least ``load`` [N] can be held (0 if nowhere)."""
        ok = self.load >= load
        return float(self.s[ok].max()) if ok.any() else 0.0


def reach_capacity(arm: Arm, channel: str, p_max: float | None = None, n: int = 60,
                   f_max: float = 10.0) -> ReachCapacity:
    """Opposing follower load ramped at ``p_max`` until equilibrium ends (bracketed).

    A planar analysis (Section 5, Fig. 11d: loads in the x-z bend plane).
    """
    _planar_only(arm, 'reach_capacity')
    _channel_of(arm, channel)
    p_max = arm.law.p_max if p_max is None else p_max
    free = solve(arm, {channel: p_max})
    sign = float(np.sign(free.tip_position[0]) or 1.0)
    found = capacity(arm, {channel: p_max}, lambda f: follower_load(f, True, sign),
                     f_max=f_max, n=n)
    cap = found.branch_capacity
    loads = np.linspace(0.0, cap, n)
    seq = solve_sequence(arm, [{channel: p_max}] * n, [follower_load(f, True, sign)
                                                        for f in loads])
    ok = np.array([s.converged for s in seq])
    tips = np.array([s.tip_position for s in seq])[ok]
    loads = loads[ok]
    seg = np.linalg.norm(np.diff(tips, axis=0), axis=1)
    s_from_center = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    return ReachCapacity(s_from_center, loads, tips, cap, found.end)
