# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Exact sensitivities of a solved shape: d(plate poses)/d(pressures, tip force).

The free-plane integration carries its variational equations (``_kernels.tangent_free``):
the shooting residual's derivatives in the unknowns ``u`` and in the inputs ``theta``
(channel pressures [Pa], then the tip force [N]), and the state's at every node.  At the
equilibrium the implicit function theorem gives ``du/dtheta = -(dr/du)^-1 dr/dtheta``, so

    d(node)/d(theta) = d(node)/du du/dtheta + d(node)/d(theta)|_u.

A planar state is linearized by the planar kernel that solved it (``_kernels.tangent_planar``): the
pressure and in-plane tip-force columns are exact derivatives of that discrete solution.
The out-of-plane tip force moves nothing in the plane (symmetry); its column is the 3-D
kernel's for an arm with out-of-plane stiffness and zero for ``planar: true`` arms.  A
spatial arm solved with ``bend_plane: fixed`` is linearized by the fixed-plane kernel
(``_kernels.tangent_fixed``); the inputs that plane cannot carry (they twist the tip, which it
leaves unbalanced) are NaN columns, named in ``unavailable``; a fixed-plane state with a
straight segment base (:data:`STRAIGHT_BASE`), or one where the shooting run does not
converge, gets central differences of
:func:`~softarm_model.statics.solve` (``method = 'finite_difference'``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ._kernels import layout as kl
from ._kernels.compile import compile_arm, compile_loads
from ._kernels.layout import tangent
from ._paths import _buffers, _shoot, _view
from .errors import InputError

if TYPE_CHECKING:
    from .design import Arm
    from .loads import Loads
    from .result import ArmState

__all__ = ['Sensitivities', 'sensitivities']

_POLISH_ITER = 12


@dataclass(frozen=True, eq=False)
class Sensitivities:
    """First derivatives of the solved shape, base frame, SI units.

    ``tip`` (3, n_channels) [m/Pa] and ``plates`` (n_plates, 3, n_channels) [m/Pa] with
    respect to the channel pressures; ``tip_force`` (3, 3) [m/N] and ``plates_force``
    (n_plates, 3, 3) [m/N] with respect to the fixed-direction tip force
    (``Loads.tip_force``).  ``tip_rotation`` (3, n_channels) [rad/Pa] and
    ``tip_rotation_force`` (3, 3) [rad/N]: the tip plate's small rotation (a rotation
    vector in the base frame); ``plate_rotation`` (n_plates, 3, n_channels) [rad/Pa] and
    ``plate_rotation_force`` (n_plates, 3, 3) [rad/N]: every plate's (None where not
    computed).  ``condition``: condition number of the scaled shooting
    Jacobian (it grows without bound at a fold, where the first-order answer fails);
    ``method``: ``'variational'`` or ``'finite_difference'``; ``tip_offset`` [m]: distance
    between the linearization point and the state's tip (the two kernels' discretizations
    differ by this).  ``one_sided``: an actuator sits at the law's zero-force point, where
    dF/d(strain) jumps between tension and compression (an unloaded arm: every actuator);
    the derivatives are then those of the tension side, and a load that pushes the other
    way meets a different stiffness (measured on the unloaded 30 mm arm: 0.0222 vs 0.0174
    m/N).  ``unavailable``: inputs whose columns are NaN because no equilibrium exists
    next to the state in that direction (the fixed bend plane cannot carry the tip torque
    that most off-plane pressure changes cause).  ``forces``: False for
    ``sensitivities='pressures'`` (the tip-force columns were not computed).
    ``tip_compliance_min`` [m/N]: the smallest eigenvalue of the symmetric part of
    ``tip_force``; ``unstable``: True where it is negative under conservative loads (dead
    forces and gravity, no cables or follower loads, a fixed tip moment in the plane only):
    a small tip force then moves the tip against itself, which no stable equilibrium allows
    (the compliance of a stable one is positive semi-definite; a planar arm under
    compression past its out-of-plane buckling load shows it first).  False: no such
    eigenvalue (a mode that does not move the tip is not seen); None: not checked (no
    force columns, or loads that are not conservative).
    """

    tip: np.ndarray
    plates: np.ndarray
    tip_force: np.ndarray
    plates_force: np.ndarray
    tip_rotation: np.ndarray
    tip_rotation_force: np.ndarray
    condition: float
    method: str
    tip_offset: float = 0.0
    one_sided: bool = False
    unavailable: tuple = ()        # inputs whose column is NaN (see the fixed plane)
    forces: bool = True            # the tip-force columns were computed (not 'pressures')
    tip_compliance_min: float = float('nan')   # [m/N], see ``unstable``
    unstable: bool | None = None
    arm: object = field(default=None, repr=False)      # what was linearized (for checks)
    loads: object = field(default=None, repr=False)
    steps: int = 0
    tol: float = 0.0
    plate_rotation: np.ndarray | None = None
    plate_rotation_force: np.ndarray | None = None


def _tangent_for(ca, n_m: int, n_f: int, n_ch: int, force_dirs: tuple):
    """The directions (unknowns, channel pressures, the tip force components
    ``force_dirs``) as a Tangent; scratch cached per compiled arm, size and thread (outputs
    are copied out before the next call)."""
    import threading
    key = ('_sens_tangent', n_m, n_f, n_ch, force_dirs, threading.get_ident())
    tg = ca.__dict__.get(key)
    if tg is not None:
        return tg
    n_u = n_m + n_f
    tg = tangent(n_u + n_ch + len(force_dirs), n_u, ca.n_nodes, len(ca.group_channel), n_u,
                 n_m, n_f)
    for g, c in enumerate(ca.group_channel):
        tg.dP[g, n_u + c] = 1.0
    for k, d in enumerate(force_dirs):
        tg.dF[d, n_u + n_ch + k] = 1.0
    ca.__dict__[key] = tg
    return tg


def _shape_dependent_tip_force(state, cl) -> np.ndarray:
    """The cable and follower tip force [N] (base frame) on the solved shape."""
    rt, pt = state.rotations[-1], state.backbone[-1]
    ft = rt @ cl.f_loc
    for t, a in zip(cl.cab_t, cl.cab_a):
        d = a - pt
        n = np.linalg.norm(d)
        if n > 0:
            ft = ft + t * d / n
    return ft


def _rotation_vector_tangents(rot: np.ndarray, d_frame: np.ndarray) -> np.ndarray:
    """Small rotations (n, 3, k) of n frames ``rot`` (n, 3, 3) whose columns e_x, e_y, e_z
    move by ``d_frame`` (n, 9, k: e_x, e_y, e_z stacked): omega = 1/2 sum_i e_i x de_i."""
    e = np.swapaxes(rot, 1, 2)                     # (n, i, component): the columns
    d = d_frame.reshape(d_frame.shape[0], 3, 3, -1)   # (n, i, component, k)

    def dot(a, b):                                 # sum over the frame's vectors i
        return np.einsum('ni,nik->nk', a, b)
    return 0.5 * np.stack([dot(e[:, :, 1], d[:, :, 2]) - dot(e[:, :, 2], d[:, :, 1]),
                           dot(e[:, :, 2], d[:, :, 0]) - dot(e[:, :, 0], d[:, :, 2]),
                           dot(e[:, :, 0], d[:, :, 1]) - dot(e[:, :, 1], d[:, :, 0])],
                          axis=1)


def sensitivities(arm: Arm, state: ArmState, loads: Loads, *, steps: int, tol: float,
                  forces: bool = True) -> Sensitivities:
    """Sensitivities of a converged ``state`` of ``arm`` under ``loads`` (module docstring).
    ``forces=False``: the pressure columns only (the tip-force ones are NaN and listed in
    ``unavailable``): what a covariance from pressure noise alone needs."""
    sens = _sensitivities(arm, state, loads, int(steps), float(tol), bool(forces))
    lowest, unstable = _stability(sens, loads, state.bend_plane == 'planar')
    return dataclasses.replace(sens, tip_compliance_min=lowest, unstable=unstable)


#: A tip compliance eigenvalue below -STABILITY_RTOL x the largest one is negative.  The
#: compliance of conservative loads is symmetric (reciprocity): the kernels meet that to
#: 8e-7 (planar) and 3.5e-6 (spatial) of the largest entry at 18 steps, 25x inside this.
STABILITY_RTOL = 1e-4


def conservative(loads: Loads, planar: bool) -> bool:
    """Whether ``loads`` are dead loads (no cable, follower force or follower moment; in 3-D
    no tip moment either, whose work depends on the rotation path): where an equilibrium's
    stability can be read off its tangents."""
    return not (loads.cables or np.any(loads.tip_force_local) or np.any(loads.tip_moment_local)
                or (np.any(loads.tip_moment) and not planar))


def _stability(sens, loads, planar: bool):
    """(smallest eigenvalue [m/N] of the symmetric tip compliance, unstable or None)."""
    c = sens.tip_force
    if not sens.forces or not np.isfinite(c).all():
        return float('nan'), None
    eig = np.linalg.eigvalsh(0.5 * (c + c.T))
    lowest = float(eig[0])
    if not conservative(loads, planar):
        return lowest, None
    return lowest, bool(lowest < -STABILITY_RTOL * float(np.abs(eig).max()))


def _linearize(ca, cl, n_m, state, pressures, tol, n_ch, force_dirs):
    """One shooting run from ``state``'s unknowns carrying the tangents (it polishes to
    ``tol`` if the kernel differs from the state's); returns (nodes (n, 15, n_ch + k) of
    d(node)/d(pressures, force components), the scaled Jacobian's condition, the output
    buffers), or None if it does not converge."""
    n_u = n_m + cl.n_f
    tg = _tangent_for(ca, n_m, cl.n_f, n_ch, force_dirs)
    m = np.asarray(state.internal_moment[0], float)
    u = m[[1]].copy() if n_m == 1 else m[:n_m].copy()
    if cl.n_f:
        ft = _shape_dependent_tip_force(state, cl)
        u = np.concatenate([u, ft[[0, 2]] if cl.n_f == 2 else ft])
    out = _buffers(ca)
    jac = np.zeros((n_u, n_u))
    status, _it, _fe, _norm, _node = _shoot(ca, cl, pressures, out, u, jac, False, 1.0, n_m,
                                            tol, _POLISH_ITER, tg)
    if status != kl.SH_CONVERGED:
        return None
    ju, jt = tg.dres[:, :n_u], tg.dres[:, n_u:]
    du = -np.linalg.solve(ju, jt)
    nodes = tg.node[:, :, :n_u] @ du + tg.node[:, :, n_u:]          # (n, 15, n_ch + k)
    scale = np.ones(n_u)
    scale[:n_m] = 1.0 / ca.length
    return nodes, float(np.linalg.cond(ju * scale[:, None])), out


def _sensitivities(arm, state, loads, steps, tol, forces=True) -> Sensitivities:
    if not state.converged:
        raise InputError('sensitivities need a converged state')
    n_ch = len(arm.channels)
    p = np.asarray(state.pressures, float)
    planar = state.bend_plane == 'planar'
    fixed = state.bend_plane == 'fixed'
    # Each state is linearized by the kernel that solved it: planar (in-plane force
    # components), fixed plane or free plane.
    ca = compile_arm(arm, int(steps), three_d=not planar)
    cl = compile_loads(ca, loads)
    dirs = ((0, 2) if planar else (0, 1, 2)) if forces else ()
    n_m = 1 if planar else (2 if fixed else 3)
    if fixed and _straight_base(state):
        return _finite_difference(arm, state, loads, steps=steps, tol=tol, forces=forces)
    lin = _linearize(ca, cl, n_m, state, p, min(tol, 1e-12) if fixed else tol, n_ch, dirs)
    if lin is None:
        return _finite_difference(arm, state, loads, steps=steps, tol=tol, forces=forces)
    nodes, cond, out = lin
    if forces and planar:
        # The out-of-plane force column: zero by symmetry for a planar-only arm, else the
        # 3-D kernel's (in-plane inputs move nothing out of the plane, and F_y nothing in it).
        cols = np.zeros(nodes.shape[:2] + (3,))
        cols[:, :, [0, 2]] = nodes[:, :, n_ch:]
        if not arm.planar_only:
            ca3 = compile_arm(arm, int(steps), three_d=True)
            lin3 = _linearize(ca3, compile_loads(ca3, loads), 3, state, p, tol, n_ch, (1,))
            if lin3 is None:
                return _finite_difference(arm, state, loads, steps=steps, tol=tol)
            cols[:, :, 1] = lin3[0][:, :, n_ch]
        nodes = np.concatenate([nodes[:, :, :n_ch], cols], axis=2)
    elif not forces:
        nodes = np.concatenate([nodes, np.full(nodes.shape[:2] + (3,), np.nan)], axis=2)
    missing = ()
    if fixed:
        nodes, missing = _twist_columns(arm, cl, out, ca, nodes, tol, n_ch, forces)
    rots = _view(ca, out, 'rotations')
    plate_omega = _rotation_vector_tangents(rots[ca.plate_index],
                                            nodes[ca.plate_index, 3:12])  # (n_pl, 3, k)
    omega = plate_omega[-1]                                # the tip plate is the last node
    tip_off = float(np.linalg.norm(_view(ca, out, 'backbone')[-1] - state.tip_position))
    tip, plates = nodes[-1, 0:3], nodes[ca.plate_index, 0:3]
    return Sensitivities(tip=tip[:, :n_ch], plates=plates[:, :, :n_ch],
                         tip_force=tip[:, n_ch:], plates_force=plates[:, :, n_ch:],
                         tip_rotation=omega[:, :n_ch], tip_rotation_force=omega[:, n_ch:],
                         condition=cond, method='variational', tip_offset=tip_off,
                         one_sided=_at_kink(state),
                         unavailable=missing + (() if forces else _FORCE_NAMES), arm=arm,
                         loads=loads, steps=steps, tol=tol, forces=forces,
                         plate_rotation=plate_omega[:, :, :n_ch],
                         plate_rotation_force=plate_omega[:, :, n_ch:])


_FORCE_NAMES = ('tip_force[0]', 'tip_force[1]', 'tip_force[2]')
#: The input steps [Pa, N] over which a fixed-plane column must stay an equilibrium (the
#: central differences of earlier releases: a column whose tip twist outgrows the solver's
#: acceptance within one step has no equilibrium next to the state in that direction).
_FD_STEP = (10.0, 1e-5)


#: 1/m: a fixed-plane segment base straighter than this has no bend plane of its own (the
#: kernel keeps the previous one); a perturbation then sets the plane, which the
#: linearization holds fixed, so such states get central differences instead (measured on
#: the straight spatial arm at uniform pressures: the off-plane rows were 0 against
#: +-7.7e-7 m/Pa).
STRAIGHT_BASE = 1e-6


def _straight_base(state) -> bool:
    return bool(np.any(np.abs(state.s_curvature[state.segment_nodes]) < STRAIGHT_BASE))


def _twist_columns(arm, cl, out, ca, nodes, tol, n_ch, forces):
    """The fixed plane matches two tip-moment components only; a perturbation that twists
    the tip about its axis leaves torque unbalanced and ``solve`` rejects the state
    (``fixed_plane_twist``).  Columns whose twist rate reaches the acceptance bound
    (100 x tol x length, see ``_paths._fixed_plane_twist``) within one input step are NaN
    and named."""
    rt, m = _view(ca, out, 'rotations')[-1], _view(ca, out, 'internal_moment')[-1]
    d = m - (cl.qm + rt @ cl.qm_loc)
    tip = nodes[-1]
    d_rt = tip[3:12].reshape(3, 3, -1)                  # (column, component, input)
    dd = tip[12:15] - np.einsum('kci,k->ci', d_rt, cl.qm_loc)
    twist_rate = dd.T @ rt[:, 2] + d_rt[2].T @ d                   # d(twist)/d(input)
    names = list(arm.channels) + [f'tip_force[{k}]' for k in range(3)]
    steps = [_FD_STEP[0]] * n_ch + [_FD_STEP[1]] * 3
    bound = 100.0 * tol * ca.length
    nodes = nodes.copy()
    missing = []
    for k in range(nodes.shape[2]):
        if not forces and k >= n_ch:
            continue
        if abs(twist_rate[k]) * steps[k] > bound:
            nodes[:, :, k] = np.nan
            missing.append(names[k])
    return nodes, tuple(missing)


def _at_kink(state) -> bool:
    """True where an actuator carries (numerically) no force: the law's kink."""
    on = state.actuator_mask
    scale = max(1.0, float(np.abs(state.forces[on]).max(initial=0.0)))
    return bool((np.abs(state.forces[on]) < 1e-9 * scale).any())


def _finite_difference(arm, state, loads, *, steps, tol, forces=True) -> Sensitivities:
    """Central differences of solve, warm-started from ``state``: steps of 10 Pa and 1e-5 N
    solved to 1e-12 N (the law's strain-pressure regions make larger steps average over
    region changes along s: 100 Pa gave 3e-3 relative error on the spatial arm, 10 Pa
    1e-7)."""
    import dataclasses

    from .statics import solve
    n_ch = len(arm.channels)
    p0 = np.asarray(state.pressures, float)
    cols, rots = [], []

    tol_in, tol = tol, min(tol, 1e-12)
    # Probe on the state's own bend plane (not the arm file's default).
    plane = state.bend_plane if state.bend_plane in ('fixed', 'free') else None

    def probe(p, ld):
        # Local: Newton near the state only, never a load followed to another branch (a
        # planar state's out-of-plane probe starts cold in 3-D, where a negative Jacobian
        # determinant would send a solve along the load).
        s = solve(arm, p, ld, start=state, steps=steps, tol=tol, bend_plane=plane,
                  continuation=False)
        if not s.converged:
            raise InputError(s.message)
        return s
    missing = []
    for k in range(n_ch + 3):
        if k >= n_ch and not forces:
            missing.append(f'tip_force[{k - n_ch}]')
            cols.append(np.full((arm.n_plates, 3), np.nan))
            rots.append(np.full((arm.n_plates, 3), np.nan))
            continue
        try:
            if k < n_ch:               # one-sided where p - h would leave [0, p_max]
                h = 10.0
                hi, lo = p0.copy(), p0.copy()
                hi[k], lo[k] = p0[k] + h, max(p0[k] - h, 0.0)
                a, b = probe(hi, loads), probe(lo, loads)
                span = hi[k] - lo[k]
            else:
                h, d = 1e-5, k - n_ch
                f_hi, f_lo = (np.array(loads.tip_force, float) for _ in range(2))
                f_hi[d] += h
                f_lo[d] -= h
                a = probe(p0, dataclasses.replace(loads, tip_force=tuple(f_hi)))
                b = probe(p0, dataclasses.replace(loads, tip_force=tuple(f_lo)))
                span = 2 * h
        except InputError:
            # The fixed plane cannot carry this perturbation (it twists the tip), or a
            # fold: that column is unavailable, not invented.
            missing.append(arm.channels[k] if k < n_ch else f'tip_force[{k - n_ch}]')
            cols.append(np.full((arm.n_plates, 3), np.nan))
            rots.append(np.full((arm.n_plates, 3), np.nan))
            continue
        cols.append((a.plate_positions - b.plate_positions) / span)
        d_frame = np.swapaxes(a.rotations[a.plate_index] - b.rotations[b.plate_index], 1, 2)
        rots.append(_rotation_vector_tangents(
            state.rotations[state.plate_index],
            d_frame.reshape(-1, 9, 1) / span)[:, :, 0])
    if len(missing) == n_ch + 3:
        raise InputError(f'finite-difference sensitivities: no equilibrium at any probe '
                         f'({missing}); the state is at or near a fold')
    plates = np.stack(cols, axis=-1)                                # (n_pl, 3, n_ch + 3)
    plate_omega = np.stack(rots, axis=-1)                           # (n_pl, 3, n_ch + 3)
    omega = plate_omega[-1]
    return Sensitivities(tip=plates[-1, :, :n_ch], plates=plates[:, :, :n_ch],
                         tip_force=plates[-1, :, n_ch:], plates_force=plates[:, :, n_ch:],
                         tip_rotation=omega[:, :n_ch], tip_rotation_force=omega[:, n_ch:],
                         plate_rotation=plate_omega[:, :, :n_ch],
                         plate_rotation_force=plate_omega[:, :, n_ch:],
                         condition=float('nan'), method='finite_difference',
                         one_sided=_at_kink(state), unavailable=tuple(missing), arm=arm,
                         loads=loads, steps=int(steps), tol=float(tol_in), forces=forces)


class TipModel:
    """Tip position [m] and its pressure Jacobian [m/Pa] for many pressures, fast.

    For inverse statics: one free-plane shooting run per call, warm from the previous
    call, with the variational equations carried along (exact Newton, and the Jacobian of
    the solution at no extra solve).  A call whose warm start fails falls back to a cold
    :func:`~softarm_model.statics.solve` (continuation included).  Not for arms solved
    with ``bend_plane: fixed`` (most pressure changes twist the tip there; the inverse
    runs those through :func:`~softarm_model.statics.solve`).
    """

    def __init__(self, arm, loads, *, steps: int, tol: float):
        self.arm, self.loads, self.steps, self.tol = arm, loads, int(steps), float(tol)
        self.ca = compile_arm(arm, self.steps, three_d=True)
        self.cl = compile_loads(self.ca, loads)
        self.n_ch = len(arm.channels)
        self.n_u = 3 + self.cl.n_f
        self.tg = tangent(self.n_u + self.n_ch, self.n_u, self.ca.n_nodes,
                          len(self.ca.group_channel), self.n_u, 3, self.cl.n_f)
        for g, c in enumerate(self.ca.group_channel):
            self.tg.dP[g, self.n_u + c] = 1.0
        self.out = _buffers(self.ca)
        self.u, self.evaluations = None, 0
        self.seed: ArmState | None = None
        self.slope = None       # (pressures [Pa], d unknowns / d p) of the last answer

    def _cold(self, p) -> bool:
        from .statics import solve
        st = solve(self.arm, p, self.loads, steps=self.steps, tol=self.tol,
                   bend_plane='free')
        if not st.converged:
            return False
        self.seed, self.slope = st, None
        u = np.asarray(st.internal_moment[0], float).copy()
        if self.cl.n_f:
            u = np.concatenate([u, _shape_dependent_tip_force(st, self.cl)])
        self.u = u
        return True

    def __call__(self, p):
        """(converged, tip (3,), d tip / d p (3, n_channels)) at pressures ``p`` [Pa]."""
        p = np.asarray(p, float)
        last = self.__dict__.get('_last')
        if last is not None and last[0] == p.tobytes():
            self.u = last[3].copy()
            return True, last[1].copy(), last[2].copy()   # tracking: the previous answer
        self.evaluations += 1
        for attempt in range(3):
            if self.u is None and not self._cold(p):
                return False, None, None
            u = self._predicted(p) if attempt == 0 else self.u.copy()
            if u is None:
                continue
            jac = np.zeros((self.n_u, self.n_u))
            status, _it, _fe, _n, _node = _shoot(self.ca, self.cl, p, self.out, u, jac, False,
                                                 1.0, 3, self.tol, _POLISH_ITER, self.tg)
            if status == kl.SH_CONVERGED:
                break
            if attempt == 1:
                self.u = None               # lost the branch: cold solve, then once more
        else:
            return False, None, None
        self.u = u
        ju, jt = self.tg.dres[:, :self.n_u], self.tg.dres[:, self.n_u:]
        du_dp = -np.linalg.solve(ju, jt)
        node = self.tg.node[-1, 0:3]
        jac_tip = node[:, self.n_u:] + node[:, :self.n_u] @ du_dp
        self.slope = (p.copy(), du_dp)
        tip = _view(self.ca, self.out, 'backbone')[-1].copy()
        self._last = (p.tobytes(), tip, jac_tip, u.copy())
        return True, tip.copy(), jac_tip.copy()

    def _predicted(self, p):
        """The last answer's unknowns moved to ``p`` along their exact derivative d u / d p
        (O(dp^2) from the answer instead of O(dp)), for small pressure steps only, as the
        warm-start predictor of :func:`~softarm_model.statics.solve` (across large ones a
        linear extrapolation can land on another equilibrium); None where it does not
        apply (the plain warm start follows)."""
        from .statics import PREDICTOR_STEP
        if self.slope is None or self.u is None:
            return None
        p0, du_dp = self.slope
        dp = p - p0
        if not float(np.abs(dp).max(initial=0.0)) <= PREDICTOR_STEP * self.arm.law.p_max:
            return None
        return self.u + du_dp @ dp

    def snapshot(self):
        """The shooting unknowns of the last call (its branch)."""
        return None if self.u is None else self.u.copy()

    def restore(self, snap):
        """Continue from a :meth:`snapshot` (its branch; the cached last answer may be on
        another, so it is dropped)."""
        same = snap is not None and self.u is not None and np.array_equal(snap, self.u)
        self.u = None if snap is None else np.asarray(snap, float).copy()
        if not same:
            self.__dict__.pop('_last', None)
            self.slope = None               # the slope belongs to the last answer

    def state(self, p, snap):
        """The full :class:`~softarm_model.ArmState` at ``p`` on the branch of ``snap``
        (a warm :func:`~softarm_model.statics.solve` seeded with its unknowns)."""
        import dataclasses

        from .statics import solve
        start = None
        if self.seed is None and snap is not None:
            u_now = self.u
            self._cold(p)                       # a template state of this arm and plane
            self.u = u_now
        seed = self.seed
        if snap is not None and seed is not None and seed.shooting_unknowns is not None:
            if seed.bend_plane == 'free':
                u = snap
            else:                                   # the planar kernel's unknowns
                u = np.concatenate([[snap[1]], snap[[3, 5]] if self.cl.n_f else []])
            if len(u) == len(seed.shooting_unknowns):
                start = dataclasses.replace(seed, shooting_unknowns=u)
        return solve(self.arm, p, self.loads, start=start, steps=self.steps, tol=self.tol,
                     bend_plane='free' if not self.arm.planar else None)
