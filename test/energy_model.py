# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""An independent energy model of the arm: the check on the solver's stability index.

It shares no code with the solver's kernels.  The arm is cut into small elements of
constant stretch and curvature (exact circular arcs, torsion-free frames); the McKibben law
is written out again from Appendix A (Eqs. A.1-A.13, Table A.5, kPa inside) and integrated
to a strain energy per actuator; dead loads (tip force, point forces, plate and distributed
weights) and cables over a pulley (potential T |anchor - tip|) act on the element ends and
midpoints.  Its equilibria are the stationary points of the total potential energy, found
by Newton on its gradient from a solver state; the index is the number of negative
eigenvalues of its Hessian (load terms by complex-step differentiation, then central
differences).  The discretization differs from the solver's (RK4 on the moment equation),
so equilibria agree to the element size squared (measured: 2e-6 to 2e-5 m at the tip
with 8 elements per plate interval), and indices agree away from critical points.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

# Table A.5 (kPa inside the characterization).
KC = (265.0, 321.0, 126.0, 21.9)
KE = (9.00e4, 836.0, 62.6)
KAR = (1.04, 0.51)
KFC = (3.46e4, 5.99e3, -1.03e3, -396.0)
KPE = (1.96, -3.17, 4.23)
KPCA = (0.637, 0.453)
KPCB1 = 3.70
EPS_LIMIT, EPS_CRIT = -0.274, -0.303
KPE_B = np.sqrt(KAR[0] * KAR[1] ** 2 / KPE[0])         # continuity with A.3 at zero strain


def _poly4(k, e):
    return ((k[0] * e + k[1]) * e + k[2]) * e * e + k[3] * e


def _dpoly4(k, e):
    return ((4 * k[0] * e + 3 * k[1]) * e + 2 * k[2]) * e + k[3]


def _pcrit(e):
    """A.9: the pressure where PC-A starts, kPa."""
    return _poly4(KC, e) / (KPCA[0] * (KPCA[1] + e) ** 2) + _poly4(KFC, e)


PCRIT_B = _pcrit(EPS_LIMIT)
KPCB_B = KPCA[0] * (KPCA[1] + EPS_LIMIT) ** 2 / (-EPS_CRIT + EPS_LIMIT) ** 2     # A.13


def mckibben(e, p_pa):
    """(F [N], dF/de [N]) of Appendix A at strain ``e`` and pressure ``p_pa`` [Pa], arrays."""
    e = np.asarray(e, float)
    P = np.broadcast_to(np.asarray(p_pa, float) * 1e-3, e.shape)
    f = np.zeros(e.shape)
    df = np.zeros(e.shape)
    ext = e > 0
    fe = (KE[0] * e + KE[1]) * e * e + KE[2] * e
    dfe = (3 * KE[0] * e + 2 * KE[1]) * e + KE[2]
    pe = ext & (P > 0)
    f[ext], df[ext] = fe[ext], dfe[ext]
    if pe.any():
        ee, pp = e[pe], P[pe]
        b = KPE_B + KPE[1] * ee
        x = 1 + KPE[2] * ee
        pw = pp ** x
        f[pe] += KPE[0] * b * b * pw
        df[pe] += KPE[0] * (2 * b * KPE[1] * pw + b * b * pw * KPE[2] * np.log(pp))
    con = ~ext
    pfc = _poly4(KFC, e)
    ar = con & (P > 0) & (P >= pfc)
    g = KAR[1] + e
    f[ar] = KAR[0] * g[ar] ** 2 * (P[ar] - pfc[ar])
    df[ar] = KAR[0] * (2 * g[ar] * (P[ar] - pfc[ar]) - g[ar] ** 2 * _dpoly4(KFC, e[ar]))
    comp = con & ~ar
    fc, dfc = _poly4(KC, e), _dpoly4(KC, e)
    f[comp], df[comp] = fc[comp], dfc[comp]
    a = comp & (e >= EPS_LIMIT)
    q = KPCA[1] + e
    pca = a & (P > _pcrit(e))
    if pca.any():
        # A.8 with A.9: F_C + k q^2 (P - F_C / (k q^2) - P_FC) = k q^2 (P - P_FC).
        f[pca] = KPCA[0] * q[pca] ** 2 * (P[pca] - _poly4(KFC, e[pca]))
        df[pca] = KPCA[0] * (2 * q[pca] * (P[pca] - _poly4(KFC, e[pca]))
                             - q[pca] ** 2 * _dpoly4(KFC, e[pca]))
    b = comp & (e < EPS_LIMIT) & (P > PCRIT_B)
    if b.any():
        r = e[b] - EPS_CRIT
        k = np.where(r >= 0, KPCB_B, -KPCB1)
        f[b] = fc[b] + k * r * r * (P[b] - PCRIT_B)
        df[b] = dfc[b] + 2 * k * r * (P[b] - PCRIT_B)
    return f, df


def strain_energy(e, p_pa, n=24):
    """W(e) = int_0^e F de' [J], Gauss-Legendre on [0, e] split at zero strain."""
    x, w = np.polynomial.legendre.leggauss(n)
    e = np.asarray(e, float)
    pts = 0.5 * e[..., None] * (x + 1.0)
    f, _ = mckibben(pts, np.asarray(p_pa, float)[..., None] * np.ones_like(pts))
    return 0.5 * e * (f * w).sum(axis=-1)


def _rot(v):
    """Rodrigues' rotation matrices for rotation vectors ``v`` (..., 3), complex-safe."""
    th2 = (v * v).sum(axis=-1)[..., None, None]
    small = np.abs(th2) < 1e-16
    th2s = np.where(small, 1.0, th2)
    th = np.sqrt(th2s)
    a = np.where(small, 1.0 - th2 / 6.0, np.sin(th) / th)
    b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(th)) / th2s)
    k = np.zeros(v.shape[:-1] + (3, 3), dtype=v.dtype)
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + a * k + b * (k @ k)


@dataclass
class EnergyArm:
    """The discretized arm: element lengths, actuator offsets and pressures per element,
    masses, the loads, and whether it bends in its plane only (``planar``)."""

    h: np.ndarray           # (n_el,) reference lengths [m]
    ax: list                # per element: actuator x offsets [m]
    ay: list
    p: list                 # per element: actuator pressures [Pa]
    mass_mid: np.ndarray    # (n_el,) distributed mass of each element [kg], at its midpoint
    mass_node: np.ndarray   # (n_el + 1,) plate masses [kg]
    gravity: np.ndarray
    tip_force: np.ndarray
    node_force: np.ndarray  # (n_el + 1, 3) point forces [N]
    cables: list            # (tension [N], anchor [m])
    planar: bool
    node_of_plate: np.ndarray

    @property
    def n_var(self) -> int:
        return len(self.h) * (2 if self.planar else 3)

    def split(self, q):
        """(lam, kx, ky) per element from the variables."""
        n = len(self.h)
        if self.planar:
            return q[:n], q[n:], np.zeros_like(q[n:])
        return q[:n], q[n:2 * n], q[2 * n:]

    def shape(self, q):
        """Node positions (..., n + 1, 3), element midpoints (..., n, 3) and node frames for
        variables ``q`` (..., n_var); complex-safe (the complex step)."""
        lam, kx, ky = self.split(np.moveaxis(q, -1, 0))
        lam, kx, ky = (np.moveaxis(a, 0, -1) for a in (lam, kx, ky))
        batch = q.shape[:-1]
        n = len(self.h)
        r = np.zeros(batch + (n + 1, 3), dtype=q.dtype)
        mid = np.zeros(batch + (n, 3), dtype=q.dtype)
        R = np.broadcast_to(np.eye(3), batch + (3, 3)).astype(q.dtype)
        frames = [R]
        for j in range(n):
            h = self.h[j]
            k = np.stack([kx[..., j], ky[..., j], np.zeros_like(kx[..., j])], axis=-1)
            rv = h * np.stack([-ky[..., j], kx[..., j], np.zeros_like(kx[..., j])], axis=-1)
            # Arc of bend angle phi = |k| h towards k (body frame), length lam h.
            def chord(frac):
                phi2 = (k * k).sum(axis=-1) * (frac * h) ** 2
                small = np.abs(phi2) < 1e-12
                phi2s = np.where(small, 1.0, phi2)
                ph = np.sqrt(phi2s)
                s1 = np.where(small, 1.0 - phi2 / 6.0, np.sin(ph) / ph)
                c1 = np.where(small, 0.5 - phi2 / 24.0, (1.0 - np.cos(ph)) / phi2s)
                ll = lam[..., j] * frac * h
                body = np.stack([c1 * frac * h * k[..., 0], c1 * frac * h * k[..., 1], s1],
                                axis=-1) * ll[..., None]
                return np.einsum('...ab,...b->...a', R, body)
            mid[..., j, :] = r[..., j, :] + chord(0.5)
            r[..., j + 1, :] = r[..., j, :] + chord(1.0)
            R = R @ _rot(rv)
            frames.append(R)
        return r, mid, np.stack(frames, axis=-3)

    def load_potential(self, q):
        """Potential of the loads [J] (dead loads: minus their work; cables: T |a - tip|)."""
        r, mid, _f = self.shape(q)
        g = self.gravity
        v = -(self.mass_mid[:, None] * g[None, :] * mid).sum(axis=(-1, -2))
        v -= (self.mass_node[:, None] * g[None, :] * r).sum(axis=(-1, -2))
        v -= (self.node_force * r).sum(axis=(-1, -2))
        v -= (r[..., -1, :] * self.tip_force).sum(axis=-1)
        for t, a in self.cables:
            d = a - r[..., -1, :]
            v = v + t * np.sqrt((d * d).sum(axis=-1))
        return v

    def strains(self, q):
        lam, kx, ky = self.split(q)
        return [lam[j] - 1.0 - self.ax[j] * kx[j] - self.ay[j] * ky[j]
                for j in range(len(self.h))]

    def energy(self, q):
        """Total potential energy [J]."""
        w = sum(self.h[j] * strain_energy(e, self.p[j]).sum()
                for j, e in enumerate(self.strains(q)))
        return float(w + self.load_potential(q[None])[0])

    def _strain_parts(self, q):
        """Gradient and Hessian of the strain energy (element-block diagonal)."""
        n = len(self.h)
        grad = np.zeros(self.n_var)
        hess = np.zeros((self.n_var, self.n_var))
        for j, e in enumerate(self.strains(q)):
            f, df = mckibben(e, self.p[j])
            cols = [j, n + j] if self.planar else [j, n + j, 2 * n + j]
            gvec = np.stack([np.ones_like(e), -self.ax[j], -self.ay[j]])[:len(cols)]
            grad[cols] += self.h[j] * gvec @ f
            hess[np.ix_(cols, cols)] += self.h[j] * (gvec * df) @ gvec.T
        return grad, hess

    def load_gradient(self, q):
        """Gradient of the load potential by the complex step (exact to rounding), for one
        ``q`` (n_var,) or a batch (m, n_var)."""
        n = self.n_var
        qc = q.astype(complex)[..., None, :] + 1e-30j * np.eye(n)
        return self.load_potential(qc).imag / 1e-30

    def gradient(self, q):
        g, _h = self._strain_parts(q)
        return g + self.load_gradient(q)

    def hessian(self, q, step=1e-6):
        """Hessian: the strain part analytic, the load part by central differences of its
        complex-step gradient."""
        _g, hs = self._strain_parts(q)
        n = self.n_var
        e = step * np.eye(n)
        g = self.load_gradient(np.concatenate([q + e, q - e]))       # (2n, n), one batch
        hl = (g[:n] - g[n:]).T / (2 * step)
        hl = 0.5 * (hl + hl.T)
        return hs + hl

    def from_state(self, state):
        """Element variables from a solver state: node values averaged per element."""
        lam = np.asarray(state.stretch)
        kap = np.asarray(state.curvature)
        m = 0.5 * (lam[:-1] + lam[1:])
        kx = 0.5 * (kap[:-1, 0] + kap[1:, 0])
        ky = 0.5 * (kap[:-1, 1] + kap[1:, 1])
        idx = self._state_map
        m, kx, ky = m[idx], kx[idx], ky[idx]
        return np.concatenate([m, kx] if self.planar else [m, kx, ky])

    def equilibrium(self, q0, tol=1e-10, max_iter=60):
        """Newton on the gradient from ``q0`` (damped by the energy); (q, converged)."""
        q = q0.copy()
        hmat = None
        for it in range(max_iter):
            g = self.gradient(q)
            if np.abs(g).max() < tol:
                return q, True
            if hmat is None or it % 4 == 0:      # chord Newton: a Hessian every 4 steps
                hmat = self.hessian(q)
            dq = -np.linalg.solve(hmat, g)
            t = 1.0
            gn = np.abs(g).max()
            for _ls in range(30):
                if np.abs(self.gradient(q + t * dq)).max() < gn:
                    break
                t *= 0.5
            q = q + t * dq
        return q, np.abs(self.gradient(q)).max() < tol

    def index(self, q) -> tuple:
        """(negative eigenvalues of the Hessian, the smallest eigenvalue relative to the
        largest |eigenvalue|) at ``q``, in variables scaled by the element stiffness."""
        hmat = self.hessian(q)
        d = np.sqrt(np.abs(np.diag(hmat))) + 1e-300
        ev = np.linalg.eigvalsh(hmat / np.outer(d, d))
        return int(np.sum(ev < 0)), float(ev[0] / np.abs(ev).max()), ev

    def tip(self, q):
        r, _m, _f = self.shape(q[None])
        return r[0, -1].real

    def descend(self, q0, t_end=1e6, tol=1e-9):
        """Energy descent: the gradient flow dq/dt = -D^-1 grad E (D: the strain Hessian's
        diagonal, a positive metric) from ``q0`` until it rests, then Newton to polish."""
        _g, hs = self._strain_parts(q0)
        dinv = 1.0 / np.maximum(np.abs(np.diag(hs)), 1e-12)

        def rhs(_t, q):
            return -dinv * self.gradient(q)

        def rest(_t, q):
            return np.abs(self.gradient(q)).max() - 1e-7
        rest.terminal = True
        sol = solve_ivp(rhs, (0.0, t_end), q0, method='LSODA', events=rest, rtol=1e-6,
                        atol=1e-9)
        q = sol.y[:, -1]
        return self.equilibrium(q, tol=tol)


def build(arm, pressures, loads, per_interval=4) -> EnergyArm:
    """The energy model of ``arm`` at ``pressures`` [Pa, channel order] under ``loads``
    (``sm.Loads``), with ``per_interval`` elements between consecutive plates."""
    import softarm_model as sm  # public API only: the design and the loads
    planar = arm.planar_only
    h, ax, ay, pp, mmid = [], [], [], [], []
    node_plate = [0]            # the node of each plate (shared plates once)
    p = np.asarray(sm.pressure_vector(arm, pressures), float)
    for k, seg in enumerate(arm.segments):
        axs = np.array([a.x for a in seg.actuators])
        ays = np.array([a.y for a in seg.actuators])
        ps = np.array([p[arm.channels.index(a.channel)] for a in seg.actuators])
        for i, (s0, s1) in enumerate(zip(seg.plates, seg.plates[1:])):
            for _ in range(per_interval):
                hh = (s1 - s0) / per_interval
                h.append(hh)
                ax.append(axs)
                ay.append(ays)
                pp.append(ps)
                mmid.append(seg.mass * hh / seg.length)
            node_plate.append(len(h))
    n = len(h)
    mass_node = np.zeros(n + 1)
    first = 0                   # global index of the segment's base plate
    for seg in arm.segments:
        for i, m in enumerate(seg.plate_masses):
            mass_node[node_plate[first + i]] += m
        first += len(seg.plates) - 1
    g = np.zeros(3) if loads.gravity is None else np.asarray(loads.gravity, float)
    node_force = np.zeros((n + 1, 3))
    for pf in loads.point_forces:
        node_force[node_plate[pf.plate]] += np.asarray(pf.force, float)
    tip = np.asarray(loads.tip_force, float).copy()
    if loads.friction is not None:
        tip += loads.friction.tip_force(arm.mass)
    cables = [(c.tension, np.asarray(c.anchor, float)) for c in loads.cables]
    em = EnergyArm(np.asarray(h), ax, ay, pp, np.asarray(mmid), mass_node, g, tip,
                   node_force, cables, planar, np.asarray(node_plate))
    return em


def attach_state_map(em: EnergyArm, state):
    """For each element, the solver step that contains its midpoint (to map a state)."""
    s_el = np.cumsum(em.h) - 0.5 * em.h
    s_nodes = np.asarray(state.s)
    em._state_map = np.clip(np.searchsorted(s_nodes, s_el) - 1, 0, len(s_nodes) - 2)
    return em


def check_state(arm, state, loads, per_interval=4):
    """The energy model's equilibrium next to ``state`` and its index: (index, relative
    smallest eigenvalue, tip distance to the state's [m], converged)."""
    em = attach_state_map(build(arm, state.pressures, loads, per_interval), state)
    q, ok = em.equilibrium(em.from_state(state))
    idx, rel, _ev = em.index(q)
    return idx, rel, float(np.linalg.norm(em.tip(q) - state.tip_position)), ok, em, q
