# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Is an equilibrium one the arm can rest in?  The stability index of a solved state.

The index is the number of unstable directions of the second variation of the total
potential energy at the equilibrium (0: stable).  It is counted from the Jacobi fields
(conjugate points, ``_kernels.maslov.maslov_index``) of the model the arm file declares: in the
plane for ``planar: true`` arms, in 3-D otherwise.  A planar arm's in-plane state is
linearized by the planar kernel with its out-of-plane rows (``_kernels.tangent_planar``): the arm
can fall sideways out of its plane, which an in-plane analysis cannot see.

Loads: dead loads (tip force, point forces, gravity, friction as a tip force) are
conservative; a cable over a pulley is too (potential ``T |anchor - tip|``): its index is
that of the cable frozen as a dead force, corrected by the cable's lateral stiffness
``K = T / d (I - u u^T)`` at the tip:

    index = index_frozen - neg(C) + neg(C + C K C)

with ``C`` the frozen tip compliance (a Schur-complement split of the variations into
those that leave the tip in place and the responses to tip forces).  Follower loads and a
tip moment in 3-D do no work along a potential: their states are not assessed
(``Stability.index`` None).
"""
from __future__ import annotations

import math
import threading
from typing import NamedTuple

import numpy as np

from ._kernels import layout as kl
from ._kernels.entry import maslov_index
from ._kernels.layout import MASLOV_SCRATCH, PackedTangent, tangent
from ._paths import _has_width, _shoot, _view

__all__ = ['Stability', 'UNASSESSED', 'assess', 'count', 'directions', 'out_of_plane_mode']

#: The conjugate-point count is resolved where it lies this close to an integer, no Maslov
#: phase step exceeds :data:`MAX_PHASE_STEP` and Phi(L)^-1 keeps this relative accuracy.
INTEGER_ATOL = 0.05
MAX_PHASE_STEP = 2.0        # rad (pi would be ambiguous)
MAX_INVERSE_LOSS = 1e-4
#: A typical actuator stiffness dF/d(strain) [N] for the symplectic scaling of the phase
#: (only its order of magnitude matters: the count does not depend on it).
_K_REF = 50.0


class Stability(NamedTuple):
    """Stability of an equilibrium.

    ``index``: unstable directions of the second variation (0 = stable), None where not
    assessed; ``stable``: ``index == 0`` (None where not assessed); ``method``:
    ``'conjugate_points'``, ``'unloaded'`` (no load: the section stiffness alone) or
    ``'not_assessed'``; ``detail``: the counts in words, the cable correction, or why it
    was not assessed; ``phase_step`` [rad]: the largest step of the Maslov phase along
    the grid (the count's resolution).  A planar arm's index splits into ``in_plane`` and
    ``out_of_plane`` (sideways buckling) parts; None elsewhere.
    """

    index: int | None           # type: ignore[assignment]  # shadows tuple.index
    stable: bool | None
    method: str
    detail: str = ''
    phase_step: float = 0.0
    in_plane: int | None = None
    out_of_plane: int | None = None


UNLOADED = Stability(0, True, 'unloaded', 'no load: the section stiffness alone')


def UNASSESSED(why: str) -> Stability:
    """A state whose stability is not assessed, and why."""
    return Stability(None, None, 'not_assessed', why)


def conservative(loads, in_plane: bool) -> bool:
    """Dead loads and cables (no follower force or moment; in 3-D no tip moment, whose
    work depends on the rotation path)."""
    key = '_conservative'
    memo = loads.__dict__.get(key)              # Loads are immutable: memoized on them
    if memo is None:
        follower = any(loads.tip_force_local) or any(loads.tip_moment_local)
        memo = (follower, any(loads.tip_moment))
        object.__setattr__(loads, key, memo)
    return not (memo[0] or (memo[1] and not in_plane))


class Directions(NamedTuple):
    """A kernel's stability tangent and how to read it: the tangent (the shooting unknowns,
    then the base rotations; a planar arm's out-of-plane directions after), the blocks
    counted apart (cols_r, cols_m, comps per block: a planar arm's in-plane and
    out-of-plane parts), the column of a sideways tip force (-1: none), and whether the
    planar arm's out-of-plane rows are in it."""

    tangent: PackedTangent
    blocks: tuple
    col_fy: int
    oop: bool


def directions(ca, n_m: int, n_f: int) -> Directions:
    """The stability tangent of a kernel (cached per arm, size and thread)."""
    oop = n_m == 1 and not ca.arm.planar_only and _width(ca)
    key = ('_stability_tangent', n_m, n_f, oop, threading.get_ident())
    hit = ca.__dict__.get(key)
    if hit is not None:
        return hit
    n_u = n_m + n_f
    n_g = len(ca.group_channel)
    col_fy = -1
    if n_m == 3:                                  # free plane: rotations about x, y, z
        tg = tangent(n_u + 3, n_u, ca.n_nodes, n_g, n_u, 3, n_f)
        eye = np.eye(3)
        for k in range(3):
            for i in range(3):                    # de_i = e_k x e_i (rows 3 + 3 i)
                tg.Y0[3 + 3 * i:6 + 3 * i, n_u + k] = np.cross(eye[k], eye[i])
        blocks: tuple = ((np.arange(n_u, n_u + 3), np.arange(3), np.arange(3)),)
    else:                                         # planar: theta, then out of the plane
        n_in = n_u + 1
        nd = n_in + (4 + (1 if n_f else 0) if oop else 0)
        tg = tangent(nd, n_u, ca.n_nodes, n_g, n_u, 1, n_f, n_in)
        tg.Y0[0, n_u] = 1.0                       # d theta(0): omega_y
        blocks = ((np.array([n_u]), np.array([0]), np.array([1])),)
        if oop:
            o = n_in
            tg.Y0[7, o] = tg.Y0[8, o + 1] = 1.0   # dM_x, dM_z at the base
            tg.Y0[4, o + 2] = tg.Y0[5, o + 3] = 1.0   # omega = a e_x, b e_z
            if n_f:
                tg.dF[1, o + 4] = 1.0
                col_fy = o + 4
            blocks += ((np.array([o + 2, o + 3]), np.array([o, o + 1]), np.array([0, 2])),)
    hit = Directions(tg, blocks, col_fy, oop)
    ca.__dict__[key] = hit
    return hit


def _block_scales(ca, cl, dirs: Directions) -> tuple:
    """:func:`_scale` of each block of ``dirs``, memoized on the compiled loads."""
    key = ('_block_scales', dirs.oop, len(dirs.blocks[0][2]))    # which blocks (directions)
    hit = cl.__dict__.get(key)
    if hit is None:
        hit = cl.__dict__[key] = tuple(_scale(ca, cl, b[2]) for b in dirs.blocks)
    return hit


def _scale(ca, cl, comps) -> np.ndarray:
    """The symplectic scaling per component: a^2 = sqrt(k EI), with EI a typical bending
    stiffness about that base axis and k the load's size, so that the phase turns at
    about sqrt(k / EI) per metre instead of at the compliance's pace."""
    key = ('_stability_scale', tuple(int(c) for c in comps))
    hit = cl.__dict__.get(key)
    if hit is not None:
        return hit
    seg = ca.arm.segments[0]
    ax = np.array([a.x for a in seg.actuators])
    ay = np.array([a.y for a in seg.actuators])
    ei = _K_REF * np.array([max(float(ay @ ay), 1e-12), max(float(ax @ ax), 1e-12), 0.0])
    ei[2] = 0.5 * (ei[0] + ei[1])
    load = (float(np.abs(cl.fa[0]).sum()) + float(cl.cab_t.sum())
            + float(np.abs(cl.f_loc).sum()) + float(np.abs(cl.qm).sum()) / ca.length)
    k = max(load, 1e-3)
    hit = np.array([(k * ei[c]) ** 0.25 for c in comps])
    cl.__dict__[key] = hit
    return hit


#: An unstable verdict, and any count where the Maslov phase turns by more than
#: ``REFINE_PHASE`` per grid step [rad], is checked on a grid twice as fine (at most
#: :data:`REFINE_LEVELS` times), and the finest count is the index.  Soft sections
#: (actuators near the largest compressive force the law gives them) make the Jacobi
#: fields turn fast, and a grid that represents the shape to 0.02 mm can misplace a
#: conjugate point there.  Measured: planar_20mm nearly unpressurized under 1.2 N, strains
#: to -0.49: index 1 at 18 steps (phase steps 0.9-1.6 rad), 0 at 24, 36 and 72 steps and
#: by the energy model.
REFINE_PHASE = 1.0
REFINE_LEVELS = 2


def assess(ca, cl, loads, p, u, out, n_m: int, tol: float, alpha: float = 1.0,
           _level: int = 0) -> Stability:
    """The stability of the converged state with shooting unknowns ``u`` (one integration
    carrying the stability tangent; ``out`` is rewritten with the same shape); ``cl`` was
    compiled from ``loads`` and acts scaled by ``alpha``."""
    if not conservative(loads, n_m == 1 and ca.arm.planar_only):
        return UNASSESSED('follower loads or a tip moment in 3-D are not conservative')
    dirs = directions(ca, n_m, cl.n_f)
    jac = np.zeros((len(u), len(u)))
    uu = np.array(u, float)
    status, _it, _fe, _norm, _node = _shoot(ca, cl, p, out, uu, jac, False, alpha, n_m,
                                            max(tol, 1e-300), 0, dirs.tangent)
    if status != kl.SH_CONVERGED:
        return UNASSESSED(f'the linearization did not reproduce the state ({status})')
    return count(ca, cl, loads, p, u, out, n_m, tol, alpha, dirs, _level)


def count(ca, cl, loads, p, u, out, n_m: int, tol: float, alpha: float, dirs: Directions,
          _level: int = 0) -> Stability:
    """The index from ``dirs.tangent``'s node tangents, integrated at (or next to: within
    a Newton step of) the state whose shape ``out`` holds (:func:`assess`; a warm solve's
    first evaluation carries them, ``_strategy``)."""
    tg = dirs.tangent
    rot, mom = _view(ca, out, 'rotations'), _view(ca, out, 'internal_moment')
    scr, res = _scratch(ca)
    counts, worst = [], 0.0
    scales = _block_scales(ca, cl, dirs)
    stiff = tip = None
    if len(cl.cab_t):
        stiff = _cable_stiffness(cl, _view(ca, out, 'backbone')[-1].tolist(), alpha)
        tip = tg.node[-1] if n_m == 3 else tg.node[-1].tolist()
    for k, (cr, cm, cp) in enumerate(dirs.blocks):
        maslov_index(tg.node, rot, mom, cr, cm, cp, scales[k], scr, res)
        value, step, _asym, loss = res.tolist()
        if step > worst:
            worst = step
        if not math.isfinite(value):
            return Stability(None, None, 'not_assessed', 'a critical state (the tip family '
                             'is singular at the base: a fold or bifurcation point)', step)
        if not (abs(value - round(value)) < INTEGER_ATOL and step < MAX_PHASE_STEP
                and loss < MAX_INVERSE_LOSS):
            return Stability(None, None, 'not_assessed', f'conjugate-point count unresolved '
                             f'({value:.3f}, phase step {step:.2f} rad, inverse loss '
                             f'{loss:.1e})', step)
        n = round(value)
        if stiff is not None:
            n = _cable_index(tip, n, n_m, k, dirs.col_fy, stiff)
        counts.append(n)
    index = sum(counts)
    if (index > 0 or worst > REFINE_PHASE) and _level < REFINE_LEVELS:
        finer = _refined(ca, cl, loads, p, u, n_m, tol, alpha, _level)
        if finer is not None and finer.index != index:
            note = (f'on {ca.steps * 2 ** (REFINE_LEVELS - _level)} steps per segment at most '
                    f'({ca.steps} give {index}: that grid does not resolve the Jacobi fields)')
            return finer._replace(detail=(finer.detail.split('; on ')[0]
                                          + '; ' + note).lstrip('; '))
    if dirs.oop:
        return Stability(index, index == 0, 'conjugate_points', _split(counts[0], counts[1]),
                         worst, counts[0], counts[1])
    return Stability(index, index == 0, 'conjugate_points', '', worst)


_SPLITS: dict = {}


def _split(a: int, b: int) -> str:
    """'in-plane a, out-of-plane b' (memoized: a warm solve builds it every time)."""
    hit = _SPLITS.get((a, b))
    if hit is None:
        hit = _SPLITS[(a, b)] = f'in-plane {a}, out-of-plane {b}'
    return hit


def _refined(ca, cl, loads, p, u, n_m, tol, alpha, level) -> Stability | None:
    """The index of the same equilibrium on a grid twice as fine (Newton there from
    ``u``), or None where that grid finds no equilibrium next to it."""
    from ._kernels.compile import compile_arm, compile_loads
    from ._paths import _buffers
    fine = compile_arm(ca.arm, 2 * ca.steps, three_d=ca.spatial)
    clf = compile_loads(fine, loads)
    outf = _buffers(fine)
    uf = np.array(u, float)
    jac = np.zeros((len(uf), len(uf)))
    status, _it, _fe, _norm, _node = _shoot(fine, clf, p, outf, uf, jac, False, alpha, n_m,
                                            tol, 12)
    if status != kl.SH_CONVERGED:
        return None
    got = assess(fine, clf, loads, p, uf, outf, n_m, tol, alpha, level + 1)
    return None if got.index is None else got


def _scratch(ca):
    """The Maslov kernel's scratch and result buffers, per arm and thread."""
    key = ('_maslov_scratch', threading.get_ident())
    hit = ca.__dict__.get(key)
    if hit is None:
        hit = ca.__dict__[key] = (np.zeros(MASLOV_SCRATCH), np.zeros(4))
    return hit


def out_of_plane_mode(ca, cl, loads, p, u, out, tol, alpha=1.0) -> np.ndarray | None:
    """A planar arm's sideways critical mode at the in-plane state ``u``: the base-moment
    change (M_x, 0, M_z) [N m] along the eigenvector of the smallest eigenvalue of the
    out-of-plane family Hessian X^T J (tip rotation against tip moment), or None."""
    from ._descent import _rotation_tangent
    dirs = directions(ca, 1, cl.n_f)
    if not dirs.oop:
        return None
    jac = np.zeros((len(u), len(u)))
    status, _it, _fe, _norm, _node = _shoot(ca, cl, p, out, np.array(u, float), jac, False,
                                            alpha, 1, max(tol, 1e-300), 0, dirs.tangent)
    if status != kl.SH_CONVERGED:
        return None
    cols = [int(c) for c in dirs.blocks[1][1]]            # dM_x, dM_z at the base
    tip = dirs.tangent.node[-1]
    jm = tip[[12, 14]][:, cols]
    om = _rotation_tangent(_view(ca, out, 'rotations')[-1], tip[3:12][:, cols])[[0, 2]]
    h = om.T @ jm
    _ev, vec = np.linalg.eigh(0.5 * (h + h.T))
    v = vec[:, 0]
    return np.array([v[0], 0.0, v[1]])


def _width(ca) -> bool:
    """Every segment has actuators off the x axis (out-of-plane stiffness)."""
    return _has_width(ca.arm)


def _cable_index(tip, frozen: int, n_m: int, block: int, col_fy: int, k) -> int:
    """The index of one block (a planar arm's in-plane ``block`` 0 or out-of-plane 1;
    the whole 3-D problem) with the cables' lateral stiffness ``k`` (3 x 3 nested lists,
    :func:`_cable_stiffness`; module docstring).  ``tip``: the tangent's tip node, an
    array in 3-D, nested lists of floats in the plane."""
    if n_m == 3:
        jmm, jmf = tip[12:15, 0:3], tip[12:15, 3:6]
        xrm, xrf = tip[0:3, 0:3], tip[0:3, 3:6]
        c = xrf - xrm @ np.linalg.solve(jmm, jmf)
        c = 0.5 * (c + c.T)
        return frozen - _negative(c) + _negative(c + c @ np.array(k) @ c)
    if block == 0:                      # in the plane: x, z (2 x 2, in floats)
        t = tip                         # (plain floats: numpy's per-item cost rules here)
        jmm = t[13][0]
        f1, f2 = t[13][1] / jmm, t[13][2] / jmm
        m0, m2 = t[0][0], t[2][0]
        a = t[0][1] - m0 * f1
        d = t[2][2] - m2 * f2
        b = 0.5 * (t[0][2] - m0 * f2 + t[2][1] - m2 * f1)
        kxx, kxz, kzz = k[0][0], k[0][2], k[2][2]
        # c k c for c = [[a, b], [b, d]], k = [[kxx, kxz], [kxz, kzz]]
        t00, t01 = a * kxx + b * kxz, a * kxz + b * kzz
        t10, t11 = b * kxx + d * kxz, b * kxz + d * kzz
        s00, s01, s11 = t00 * a + t01 * b, t00 * b + t01 * d, t10 * b + t11 * d
        return frozen - _negative2(a, b, d) + _negative2(a + s00, b + s01, d + s11)
    o = col_fy - 4                      # out of the plane: y (1 x 1)
    t = tip
    j00, j01, f0 = t[12][o], t[12][o + 1], t[12][col_fy]
    j10, j11, f1 = t[14][o], t[14][o + 1], t[14][col_fy]
    det = j00 * j11 - j01 * j10
    s0, s1 = (j11 * f0 - j01 * f1) / det, (j00 * f1 - j10 * f0) / det
    c = t[1][col_fy] - t[1][o] * s0 - t[1][o + 1] * s1
    return frozen - int(c < 0.0) + int(c + c * k[1][1] * c < 0.0)


def _cable_stiffness(cl, pt, alpha: float) -> list:
    """The cables' lateral stiffness at the tip point ``pt`` (x, y, z) [m], in N/m: sum of
    alpha t / |d| (I - u u^T) over the cables (u = d / |d|, d from the tip to the anchor);
    3 x 3 nested lists of floats."""
    kxx = kxy = kxz = kyy = kyz = kzz = 0.0
    px, py, pz = float(pt[0]), float(pt[1]), float(pt[2])
    for t, a in zip(cl.cab_t.tolist(), cl.cab_a.tolist()):
        dx, dy, dz = a[0] - px, a[1] - py, a[2] - pz
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        if dist > 0.0 and math.isfinite(dist):
            g = alpha * t / dist
            ux, uy, uz = dx / dist, dy / dist, dz / dist
            kxx += g * (1.0 - ux * ux)
            kyy += g * (1.0 - uy * uy)
            kzz += g * (1.0 - uz * uz)
            kxy -= g * ux * uy
            kxz -= g * ux * uz
            kyz -= g * uy * uz
    return [[kxx, kxy, kxz], [kxy, kyy, kyz], [kxz, kyz, kzz]]


def _negative2(a: float, b: float, d: float) -> int:
    """Negative eigenvalues of [[a, b], [b, d]] (beyond rounding, as :func:`_negative`)."""
    m, r = 0.5 * (a + d), math.hypot(0.5 * (a - d), b)
    lo, hi = m - r, m + r
    floor = -1e-9 * max(1e-300, abs(lo), abs(hi))
    return int(lo < floor) + int(hi < floor)




def _negative(a: np.ndarray) -> int:
    """Negative eigenvalues of the symmetric ``a`` (beyond rounding)."""
    ev = np.linalg.eigvalsh(0.5 * (a + a.T))
    return int(np.sum(ev < -1e-9 * max(1e-300, float(np.abs(ev).max()))))
