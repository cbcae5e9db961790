# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Unloaded arms (Section 3.3): constant curvature per segment, and the closed form for
structurally minimal sections (Eqs. 16-28)."""
import math

import numpy as np

from .integrate_plane import (
    ST_LOCAL_FAIL,
    ST_OK,
    _record,
    _rot_bend,
    _section_frame,
    section_solve,
)
from .jit import njit
from .law import free_contraction_strain


@njit(allocates=True)
def constant_curvature(law_id, lc, lo, hi, seg_a, ax, ay, aw, amaxs, p, seg_st, h, spatial,
                       pos, rot, lam_o, kap_o, mom, nax_o, thb, guess):
    """Unloaded arm: one section solve per segment, exact arcs between nodes (Sec. 3.3).

    ``guess`` (n_seg, 3) holds (lam, k1, k2) starting values and receives the solutions.
    Returns (status, failed node).
    """
    rk = np.eye(3)
    pk = np.zeros(3)
    n_seg = len(seg_a) - 1
    for k in range(n_seg):
        a0, a1, amax = seg_a[k], seg_a[k + 1], amaxs[k]
        j0, j1 = seg_st[k], seg_st[k + 1]
        n_v = 3 if spatial else 2
        lam, k1, k2, ok, _it, _a, _b, _c, _e = section_solve(
            law_id, lc, lo, hi, a0, a1, ax, ay, p, aw, amax, n_v, 0.0, 0.0, 0.0, guess[k, 0],
            guess[k, 1], guess[k, 2] if spatial else 0.0)
        if not ok:
            return ST_LOCAL_FAIL, j0
        guess[k, 0], guess[k, 1], guess[k, 2] = lam, k1, k2
        kap = math.hypot(k1, k2) if spatial else k1
        tb = math.atan2(k2, k1) if spatial and kap > 1e-12 else 0.0
        cb, sb = math.cos(tb), math.sin(tb)
        thb[k] = tb
        rkb = np.empty((3, 3))
        _rot_bend(rk, cb, sb, rkb)
        s = 0.0
        last = j1 + 1 if k == n_seg - 1 else j1
        for j in range(j0, last + 1):
            th = kap * s
            # x' = lam (1 - cos th) / kap, z' = lam sin th / kap, written stably.
            half = 0.5 * th
            sinc_h = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
            xp = lam * s * sinc_h * math.sin(half)
            zp = lam * s * sinc_h * math.cos(half)
            if j == last:
                # Frame and origin of the next segment's base.
                frame = np.empty((3, 3))
                _section_frame(rkb, cb, sb, th, frame)
                for i in range(3):
                    pk[i] += rkb[i, 0] * xp + rkb[i, 2] * zp
                rk = frame
                break
            _record(j, rkb, cb, sb, pk, th, xp, zp, lam, kap, 0.0, 0.0, 0.0, 0.0, pos, rot,
                    lam_o, kap_o, mom, nax_o)
            if j < j1:
                s += h[j]
    return ST_OK, -1


@njit(allocates=True)
def closed_form_sections(law_id, lc, lo, hi, seg_a, ax, ay, p, spatial, guess):
    """Structurally minimal unloaded sections (Eqs. 16-28): zero force in every actuator.

    Each actuator sits at its free-contraction strain eps_FC(P) (Eqs. 18, 25); Eq. 7 then
    gives (lam, k1, k2) linearly.  Returns False where eps_FC does not exist.
    """
    for k in range(len(seg_a) - 1):
        a0 = seg_a[k]
        e0 = free_contraction_strain(law_id, lc, p[a0], lo, hi)
        e1 = free_contraction_strain(law_id, lc, p[a0 + 1], lo, hi)
        if not (math.isfinite(e0) and math.isfinite(e1)):
            return False
        if not spatial:
            kx = (e0 - e1) / (ax[a0 + 1] - ax[a0])
            guess[k, 0], guess[k, 1], guess[k, 2] = 1.0 + e0 + ax[a0] * kx, kx, 0.0
            continue
        e2 = free_contraction_strain(law_id, lc, p[a0 + 2], lo, hi)
        if not math.isfinite(e2):
            return False
        m = np.empty((3, 3))
        rhs = np.array([e0, e1, e2])
        for i in range(3):
            m[i, 0], m[i, 1], m[i, 2] = 1.0, -ax[a0 + i], -ay[a0 + i]
        v = np.linalg.solve(m, rhs)
        guess[k, 0], guess[k, 1], guess[k, 2] = 1.0 + v[0], v[1], v[2]
    return True
