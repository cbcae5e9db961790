# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Flatten an :class:`Arm` and its :class:`Loads` into the arrays the kernels read.

Actuators of a planar arm that share an x position and a channel strain identically and are
merged into one weighted group (Section 3.3: n actuators per side change nothing).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ..design import Arm
from ..errors import InputError
from ..loads import Loads
from .layout import (
    GEOMETRY_FIELDS,
    INT_FIELDS,
    LOAD_FIELDS,
    LOAD_INT_FIELDS,
    arm_dims,
    out_fields,
    out_offsets,
    pack,
)

__all__ = ['CompiledArm', 'CompiledLoads', 'compile_arm', 'compile_loads']


@dataclass(frozen=True, eq=False)
class CompiledArm:
    """Kernel arrays of one arm at one resolution (cached on the arm)."""

    arm: Arm
    steps: int
    spatial: bool
    law_id: int
    seg_a: np.ndarray       # group offsets per segment (n_seg + 1)
    actuator_group: np.ndarray   # group of each arm actuator (arm order)
    group_channel: np.ndarray    # channel index of each group
    seg_st: np.ndarray      # step offsets per segment (n_seg + 1)
    h: np.ndarray           # step lengths [m]
    s: np.ndarray           # node arc lengths [m]
    plate_index: np.ndarray
    plate_mass: np.ndarray  # kg per plate
    mass_beyond_a: np.ndarray   # distributed mass distal of step start, mid, end [kg]
    mass_beyond_m: np.ndarray
    mass_beyond_b: np.ndarray
    plates_beyond: np.ndarray   # (n_steps, n_plates) bool: plate p distal of step j
    minimal: bool           # structurally minimal segments only (closed form applies)
    length: float
    I: np.ndarray           # packed integer settings (layout.INT_FIELDS)
    G: np.ndarray           # packed floats (layout.GEOMETRY_FIELDS)
    out_offsets: np.ndarray  # output layout (layout.OUT_FIELDS), for the kernel
    out_fields: tuple       # the same as (name, start, stop, shape), for the Python views

    @property
    def n_out(self) -> int:
        """Size of the float output buffer."""
        return int(self.out_offsets[-1])

    @cached_property
    def mass(self) -> float:
        """The arm's total mass [kg] (``Arm.mass``, summed once)."""
        return self.arm.mass

    @cached_property
    def view_index(self) -> dict:
        """``out_fields`` by name: (start, stop, shape) of each output field, and
        ``'regions'``'s shape (``layout.packed_view``)."""
        index = {name: (a, b, shape) for name, a, b, shape in self.out_fields}
        index['regions'] = (0, 0, (len(self.s), len(self.actuator_group)))
        return index

    @cached_property
    def segment_nodes(self) -> np.ndarray:
        """Base node of each segment."""
        return self.seg_st[:-1]

    @property
    def n_nodes(self) -> int:
        """Nodes along the arm (steps + 1)."""
        return len(self.s)

    @property
    def n_actuators(self) -> int:
        """Actuators of the arm (all segments)."""
        return len(self.actuator_group)


def compile_arm(arm: Arm, steps: int, three_d: bool = False) -> CompiledArm:
    """Build (or fetch from the arm's cache) the kernel arrays for ``steps`` per segment.

    ``three_d`` compiles a planar arm for the 3-D kernel (every actuator at its own x, y),
    which out-of-plane loads need; spatial arms are always 3-D.
    """
    cache = arm.__dict__.setdefault('_compiled', {})
    key = (steps, bool(three_d or not arm.planar))
    hit = cache.get(key)
    if hit is None:
        hit = cache[key] = _compile_arm(arm, steps, not key[1])
    return hit


def _compile_arm(arm: Arm, steps: int, planar: bool) -> CompiledArm:
    ax: list[float] = []
    ay: list[float] = []
    aw: list[float] = []
    gch: list[int] = []
    seg_a: list[int] = [0]
    agroup: list[int] = []
    amaxs: list[float] = []
    yy: list[float] = []     # sum of y^2 per group: a planar group's out-of-plane second moment
    minimal = True
    for seg in arm.segments:
        groups = {}
        for a in seg.actuators:
            key = (round(a.x, 12), 0.0, a.channel) if planar else (a.x, a.y, a.channel)
            if key not in groups:
                groups[key] = len(ax)
                ax.append(a.x)
                ay.append(0.0 if planar else a.y)
                aw.append(0.0)
                yy.append(0.0)
                gch.append(arm.channels.index(a.channel))
            aw[groups[key]] += 1.0
            yy[groups[key]] += a.y * a.y
            agroup.append(groups[key])
        seg_a.append(len(ax))
        n = seg_a[-1] - seg_a[-2]
        pos = np.column_stack([ax[seg_a[-2]:], ay[seg_a[-2]:]])
        xs = {round(x, 12) for x in ax[seg_a[-2]:]}
        minimal &= (n == 2 and len(xs) == 2) if planar else (n == 3)
        amaxs.append(float(np.max(np.linalg.norm(pos, axis=1))))
    # Grid: every plate interval gets ceil(steps * interval / length) RK4 steps.
    h: Any = []                 # lists while the grid is built, then arrays
    seg_st: Any = [0]
    plate_index: Any = [0]
    s_nodes = [0.0]
    plate_mass = [arm.segments[0].plate_masses[0]]
    mu: Any = []
    base = 0.0
    for k, seg in enumerate(arm.segments):
        if k:
            plate_mass[-1] += seg.plate_masses[0]   # shared plate between segments
        for i, (p0, p1) in enumerate(zip(seg.plates, seg.plates[1:])):
            m = max(1, math.ceil(steps * (p1 - p0) / seg.length - 1e-9))
            h.extend([(p1 - p0) / m] * m)
            mu.extend([seg.mass / seg.length] * m)
            s_nodes.extend(base + p0 + (p1 - p0) * np.arange(1, m + 1) / m)
            plate_index.append(len(s_nodes) - 1)
            plate_mass.append(seg.plate_masses[i + 1])
        base += seg.length
        seg_st.append(len(h))
    s = np.asarray(s_nodes)
    h = np.asarray(h)
    mu = np.asarray(mu)
    # Distributed mass distal of s: cumulative from the tip, linear inside each step.
    tail = np.concatenate([np.cumsum((mu * h)[::-1])[::-1], [0.0]])
    mass_a, mass_b = tail[:-1], tail[1:]
    mass_m = 0.5 * (mass_a + mass_b)
    plates_s = s[np.asarray(plate_index)]
    beyond = plates_s[None, :] > s[:-1, None] + 1e-12
    law = arm.law
    fx = [a.x for seg in arm.segments for a in seg.actuators]
    fy = [a.y for seg in arm.segments for a in seg.actuators]
    seg_f = np.cumsum([0] + [len(seg.actuators) for seg in arm.segments])
    a_ch = [arm.channels.index(a.channel) for seg in arm.segments for a in seg.actuators]
    lc = np.ascontiguousarray(law.coefficients, float)
    n_seg, n_g, n_st, n_a = len(arm.segments), len(ax), len(h), len(fx)
    if planar:
        # The in-plane kernel reads no y offsets but the out-of-plane stiffness
        # (w sum F' y^2, ``tangent_planar``): a merged group's r.m.s. offset gives it.
        ay = [math.sqrt(q / w) for q, w in zip(yy, aw)]
    dims = arm_dims(n_seg, n_g, n_st, n_a, len(lc))
    I = pack(INT_FIELDS, dims, dict(
        law_id=law.law_id, spatial=0 if planar else 1, n_seg=n_seg, n_g=n_g, n_st=n_st,
        n_a=n_a, n_lc=len(lc), seg_a=seg_a, seg_st=seg_st, seg_f=seg_f, g_ch=gch, a_ch=a_ch),
        np.int64)
    G = pack(GEOMETRY_FIELDS, dims, dict(
        bounds=[*law.solver_strain_bounds, *law.strain_domain], lc=lc, ax=ax, ay=ay, aw=aw,
        amaxs=amaxs, h=h, fx=fx, fy=fy))
    n = n_st + 1
    s = np.array(s)
    plate_index = np.asarray(plate_index, np.int64)
    seg_st = np.asarray(seg_st, np.int64)
    for shared in (s, plate_index, seg_st):     # every state of this arm holds these
        shared.setflags(write=False)
    return CompiledArm(I=I, G=G, out_offsets=out_offsets(n, n_a, n_seg),
        out_fields=out_fields(n, n_a, n_seg),
        arm=arm, steps=steps, spatial=not planar, law_id=law.law_id,
        seg_a=np.asarray(seg_a, np.int64), actuator_group=np.asarray(agroup, np.int64),
        group_channel=np.asarray(gch, np.int64),
        seg_st=seg_st, h=h, s=s, plate_index=plate_index, plate_mass=np.asarray(plate_mass),
        mass_beyond_a=mass_a, mass_beyond_m=mass_m, mass_beyond_b=mass_b,
        plates_beyond=beyond, minimal=minimal, length=arm.length)


@dataclass(frozen=True, eq=False)
class CompiledLoads:
    """Kernel arrays of one load case on one compiled arm."""

    fa: np.ndarray      # (n_steps, 3) fixed distal force at step start, mid, end [N]
    fm: np.ndarray
    fb: np.ndarray
    qm: np.ndarray      # fixed tip moment [N m]
    qm_loc: np.ndarray  # follower tip moment [N m]
    f_loc: np.ndarray   # follower tip force [N]
    cab_t: np.ndarray
    cab_a: np.ndarray
    LI: np.ndarray      # packed integers (layout.LOAD_INT_FIELDS)
    LF: np.ndarray      # packed floats (layout.LOAD_FIELDS)
    n_f: int            # shape-dependent tip-force unknowns
    point_forces: np.ndarray   # (n_plates, 3) fixed forces at plates incl. plate weights [N]
    gravity: np.ndarray
    dropped: float      # largest out-of-plane component removed for a planar arm


def compile_loads(ca: CompiledArm, loads: Loads) -> CompiledLoads:
    """Resolve ``loads`` on the grid of ``ca`` (cached for the last load case)."""
    last = ca.__dict__.get('_last_loads')
    if last is not None and (last[0] is loads or last[0] == loads):
        return last[1]
    out = _compile_loads(ca, loads)
    ca.__dict__['_last_loads'] = (loads, out)
    return out


def _compile_loads(ca: CompiledArm, loads: Loads) -> CompiledLoads:
    n_pl = len(ca.plate_index)
    g = np.zeros(3) if loads.gravity is None else np.asarray(loads.gravity, float)
    pf = ca.plate_mass[:, None] * g[None, :]
    for p in loads.point_forces:
        if not -n_pl <= p.plate < n_pl:
            raise InputError(f'PointForce.plate={p.plate} out of range for {n_pl} plates')
        pf[p.plate] += p.force
    tip = np.asarray(loads.tip_force, float).copy()
    if loads.friction is not None:
        tip += loads.friction.tip_force(ca.arm.mass)
    qm = np.asarray(loads.tip_moment, float).copy()
    qm_loc = np.asarray(loads.tip_moment_local, float).copy()
    f_loc = np.asarray(loads.tip_force_local, float).copy()
    cab_t = np.array([c.tension for c in loads.cables], float)
    cab_a = np.array([c.anchor for c in loads.cables], float).reshape(-1, 3)
    dropped = 0.0
    if not ca.spatial:
        # A planar arm carries in-plane loads only (assumption 4): drop the rest, report it.
        dropped = float(max([abs(tip[1]), abs(f_loc[1]), abs(qm[0]), abs(qm[2]),
                             abs(qm_loc[0]), abs(qm_loc[2]), np.abs(pf[:, 1]).max(initial=0.0),
                             abs(g[1]) * ca.arm.mass,
                             float(cab_t[np.abs(cab_a[:, 1]) > 0.0].sum(initial=0.0))]))
        g = g * np.array([1.0, 0.0, 1.0])
        pf[:, 1] = 0.0
        tip[1] = f_loc[1] = 0.0
        qm[[0, 2]] = 0.0
        qm_loc[[0, 2]] = 0.0
        if len(cab_a):
            cab_a[:, 1] = 0.0
    fixed = tip + (ca.plates_beyond[:, :, None] * pf[None, :, :]).sum(axis=1)
    fa = fixed + ca.mass_beyond_a[:, None] * g
    fm = fixed + ca.mass_beyond_m[:, None] * g
    fb = fixed + ca.mass_beyond_b[:, None] * g
    n_f = 0
    if len(cab_t) or np.any(f_loc):
        n_f = 3 if ca.spatial else 2
    cab_a = np.ascontiguousarray(cab_a)
    dims = {'st': len(fa), 'cab': len(cab_t)}
    LI = pack(LOAD_INT_FIELDS, dims, dict(n_f=n_f, n_cab=len(cab_t)), np.int64)
    LF = pack(LOAD_FIELDS, dims, dict(fa=fa, fm=fm, fb=fb, qm=qm, qm_loc=qm_loc, f_loc=f_loc,
                                      cab_t=cab_t, cab_a=cab_a))
    return CompiledLoads(LI=LI, LF=LF, fa=fa, fm=fm, fb=fb, qm=qm, qm_loc=qm_loc, f_loc=f_loc,
                         cab_t=cab_t,
                         cab_a=cab_a, n_f=n_f, point_forces=pf, gravity=g,
                         dropped=dropped)
