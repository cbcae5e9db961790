# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The paper's approach as a baseline: the discretized equilibrium equations (Eqs. 13-15 at
every node, shape by Eq. 2 with the trapezoid rule, loads evaluated on that shape) handed
to ``scipy.optimize.fsolve`` with its finite-difference Jacobian, started cold from the
unloaded constant-curvature shape at the same pressures (as our solver's cold start).
Planar arms of any segment count and single-segment spatial arms; fixed
tip forces, tip moments, gravity, plate masses and cables.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import fsolve

import softarm_model as sm


class FsolveBaseline:
    """Discretize ``arm`` into ``n`` sections per segment and solve with fsolve."""

    def __init__(self, arm: sm.Arm, n: int):
        self.arm, self.law = arm, arm.law
        s, seg = [0.0], [0]
        base = 0.0
        for k, segm in enumerate(arm.segments):
            pts = base + np.linspace(0.0, segm.length, n + 1)[1:]
            s.extend(pts)
            seg.extend([k] * n)
            base += segm.length
        self.s = np.array(s)
        self.seg = np.array(seg)
        self.spatial = not arm.planar
        self.pos = [np.array([[a.x, a.y] for a in sg.actuators]) for sg in arm.segments]
        self.chan = [np.array([arm.channels.index(a.channel) for a in sg.actuators])
                     for sg in arm.segments]
        # Lumped distributed mass per node (trapezoid weights).
        mu = np.array([arm.segments[k].mass / arm.segments[k].length for k in self.seg])
        ds = np.diff(self.s)
        w = np.zeros(len(self.s))
        w[:-1] += 0.5 * ds * mu[1:]
        w[1:] += 0.5 * ds * mu[1:]
        self.node_mass = w
        self.plate_node = np.searchsorted(self.s, arm.plate_s - 1e-12)
        plate_mass = np.zeros(len(self.s))
        pm = [arm.segments[0].plate_masses[0]]
        for k, sg in enumerate(arm.segments):
            if k:
                pm[-1] += sg.plate_masses[0]
            pm.extend(sg.plate_masses[1:])
        plate_mass[self.plate_node] += pm
        self.node_mass = self.node_mass + plate_mass

    def _shape(self, lam, kap, tb):
        ds = np.diff(self.s)
        th = np.concatenate([[0.0], np.cumsum(0.5 * ds * (kap[1:] + kap[:-1]))])
        fx, fz = lam * np.sin(th), lam * np.cos(th)
        xp = np.concatenate([[0.0], np.cumsum(0.5 * ds * (fx[1:] + fx[:-1]))])
        zp = np.concatenate([[0.0], np.cumsum(0.5 * ds * (fz[1:] + fz[:-1]))])
        c, s_ = np.cos(tb), np.sin(tb)
        r = np.column_stack([c * xp, s_ * xp, zp])
        e_t = np.column_stack([c * np.sin(th), s_ * np.sin(th), np.cos(th)])
        e_n = np.column_stack([c * np.cos(th), s_ * np.cos(th), -np.sin(th)])
        e_b = np.array([-s_, c, 0.0])
        return r, e_t, e_n, e_b

    def residual(self, x, p, loads: sm.Loads):
        n = len(self.s)
        lam, kap = x[:n], x[n:2 * n]
        tb = x[2 * n] if self.spatial else 0.0
        r, e_t, e_n, e_b = self._shape(lam, kap, tb)
        g = np.zeros(3) if loads.gravity is None else np.asarray(loads.gravity)
        f = self.node_mass[:, None] * g[None, :]
        f[-1] += loads.tip_force
        for c in loads.cables:
            d = np.asarray(c.anchor) - r[-1]
            f[-1] += c.tension * d / np.linalg.norm(d)
        for pf in loads.point_forces:
            f[self.plate_node[pf.plate]] += pf.force
        # Distal resultant and moment about each node (Eqs. 10-12), excluding the node itself.
        f_dist = np.cumsum(f[::-1], axis=0)[::-1] - f
        rf = np.cross(r, f)
        m_dist = (np.cumsum(rf[::-1], axis=0)[::-1] - rf) - np.cross(r, f_dist)
        m_dist = m_dist + np.asarray(loads.tip_moment)
        out = []
        for j in range(n):
            k = self.seg[j] if j < n - 1 else self.seg[-1]
            a = self.pos[k]
            an = a[:, 0] * np.cos(tb) + a[:, 1] * np.sin(tb)
            strain = lam[j] - 1.0 - an * kap[j]
            force = self.law.force(strain, p[self.chan[k]])
            out.append(force.sum() - f_dist[j] @ e_t[j])                 # Eq. 13
            out.append(force @ an + m_dist[j] @ e_b)                      # Eq. 14
            if j == 0 and self.spatial:
                ab = -a[:, 0] * np.sin(tb) + a[:, 1] * np.cos(tb)
                out.append(force @ ab - m_dist[0] @ e_n[0])               # Eq. 15
        return np.asarray(out)

    def solve(self, pressures, loads: sm.Loads, xtol=1e-10):
        """Return (tip position, plate positions, converged); load ramp if the start fails."""
        p = sm.pressure_vector(self.arm, pressures)
        n = len(self.s)
        free = sm.solve(self.arm, p, method='constant_curvature')
        x = np.concatenate([np.interp(self.s, free.s, free.stretch),
                            np.interp(self.s, free.s, free.s_curvature),
                            [free.bend_angle[0] + 1e-3] if self.spatial else []])
        x0 = x.copy()
        for ramp in (1, 4, 16):
            x, ok = x0.copy(), True
            for f in np.linspace(0.0, 1.0, ramp + 1)[1:]:
                x, _info, ier, _msg = fsolve(self.residual, x, args=(p, loads.scaled(f)),
                                             full_output=True, xtol=xtol)
                ok = ier == 1
                if not ok:
                    break
            if ok:
                break
        lam, kap = x[:n], x[n:2 * n]
        r, *_ = self._shape(lam, kap, x[2 * n] if self.spatial else 0.0)
        return r[-1], r[self.plate_node], ok
