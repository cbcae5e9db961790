# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Scalar actuator force kernels F(strain, pressure) with analytic partial derivatives.

Each kernel returns ``(F [N], dF/d(strain) [N], dF/dP [N/Pa], region code)``.  Tension is
positive.  Pressures enter in Pa; the McKibben fit of Appendix A works in kPa internally.
The coefficient vector layout for the McKibben law is given by the ``MK_*`` indices
(:mod:`.layout`).
"""
import math

from .jit import njit
from .layout import (  # the law block of the kernel interface
    LAW_LINEAR,
    MK_AR,
    MK_C,
    MK_E,
    MK_EPS_CRIT,
    MK_EPS_LIMIT,
    MK_FC,
    MK_PCA,
    MK_PCB1,
    MK_PCB_B,
    MK_PCRIT_B,
    MK_PE,
    MK_PE_B,
    MK_SCALE,
    REGION_AR,
    REGION_C,
    REGION_E,
    REGION_LINEAR,
    REGION_PC_A,
    REGION_PC_B,
    REGION_PE,
)


@njit(inline=True)
def poly_c(c, e):
    """Return F_C(e) and dF_C/de (Eq. A.1)."""
    f = ((c[MK_C] * e + c[MK_C + 1]) * e + c[MK_C + 2]) * e * e + c[MK_C + 3] * e
    d = ((4.0 * c[MK_C] * e + 3.0 * c[MK_C + 1]) * e + 2.0 * c[MK_C + 2]) * e + c[MK_C + 3]
    return f, d


@njit(inline=True)
def poly_e(c, e):
    """Return F_E(e) and dF_E/de (Eq. A.2)."""
    f = ((c[MK_E] * e + c[MK_E + 1]) * e + c[MK_E + 2]) * e
    d = (3.0 * c[MK_E] * e + 2.0 * c[MK_E + 1]) * e + c[MK_E + 2]
    return f, d


@njit(inline=True)
def poly_fc(c, e):
    """Return the free-contraction pressure P_FC(e) in kPa and its strain derivative (A.4)."""
    f = ((c[MK_FC] * e + c[MK_FC + 1]) * e + c[MK_FC + 2]) * e * e + c[MK_FC + 3] * e
    d = ((4.0 * c[MK_FC] * e + 3.0 * c[MK_FC + 1]) * e + 2.0 * c[MK_FC + 2]) * e + c[MK_FC + 3]
    return f, d


@njit(inline=True)
def mckibben_eval(c, eps, p_pa):
    """McKibben characterization of Appendix A (Eqs. A.1-A.13), times the force scale
    ``c[MK_SCALE]`` (1 for Table A.5 as published)."""
    f, dfde, dfdp, region = mckibben_unscaled(c, eps, p_pa)
    s = c[MK_SCALE]
    return s * f, s * dfde, s * dfdp, region


@njit(inline=True)
def mckibben_unscaled(c, eps, p_pa):
    """McKibben characterization of Appendix A (Eqs. A.1-A.13), continuous across regions."""
    p = p_pa * 1e-3  # kPa inside the characterization only
    if eps > 0.0:
        fe, dfe = poly_e(c, eps)
        if p <= 0.0:
            return fe, dfe, 0.0, REGION_E
        b = c[MK_PE_B] + c[MK_PE + 1] * eps
        x = 1.0 + c[MK_PE + 2] * eps
        pw = math.exp(x * math.log(p))
        k1 = c[MK_PE]
        f = fe + k1 * b * b * pw
        dfde = dfe + k1 * (2.0 * b * c[MK_PE + 1] * pw + b * b * pw * c[MK_PE + 2] * math.log(p))
        dfdp = k1 * b * b * x * pw / p
        return f, dfde, dfdp * 1e-3, REGION_PE
    pfc, dpfc = poly_fc(c, eps)
    # The actuation region needs pressure: at P = 0 it shrinks to the point eps = 0, which
    # then belongs to passive compression (F = 0, the left slope k_C,4; E's k_E,3 on the
    # right), not to A.3's slope k_AR,1 k_AR,2^2 k_FC,4 that no neighbour at P = 0 has.
    if p >= pfc and p > 0.0:
        g = c[MK_AR + 1] + eps
        k1 = c[MK_AR]
        f = k1 * g * g * (p - pfc)
        dfde = k1 * (2.0 * g * (p - pfc) - g * g * dpfc)
        return f, dfde, k1 * g * g * 1e-3, REGION_AR
    fc, dfc = poly_c(c, eps)
    if eps >= c[MK_EPS_LIMIT]:
        q = c[MK_PCA + 1] + eps
        k1 = c[MK_PCA]
        d = k1 * q * q
        # Above P_crit (A.8 with A.9) the law simplifies to d * (P - P_FC).
        f_act = d * (p - pfc)
        if f_act <= fc:
            return fc, dfc, 0.0, REGION_C
        dfde = 2.0 * k1 * q * (p - pfc) - d * dpfc
        return f_act, dfde, d * 1e-3, REGION_PC_A
    pc = c[MK_PCRIT_B]
    if p <= pc:
        return fc, dfc, 0.0, REGION_C
    r = eps - c[MK_EPS_CRIT]
    k = c[MK_PCB_B] if r >= 0.0 else -c[MK_PCB1]
    f = fc + k * r * r * (p - pc)
    dfde = dfc + 2.0 * k * r * (p - pc)
    return f, dfde, k * r * r * 1e-3, REGION_PC_B


@njit(inline=True)
def linear_eval(c, eps, p_pa):
    """Linear-elastic law F = k (strain - c_p P): c[0] = k [N], c[1] = c_p [1/Pa]."""
    k = c[0]
    return k * (eps - c[1] * p_pa), k, -k * c[1], REGION_LINEAR


@njit(inline=True)
def law_eval(law_id, c, eps, p_pa):
    """Dispatch to the law kernel ``law_id``."""
    if law_id == LAW_LINEAR:
        return linear_eval(c, eps, p_pa)
    return mckibben_eval(c, eps, p_pa)


@njit
def free_contraction_strain(law_id, c, p_pa, lo, hi):
    """Strain at which the actuator force is zero at pressure ``p_pa`` (safeguarded Newton).

    Returns NaN when no zero lies in [lo, hi].
    """
    f_lo = law_eval(law_id, c, lo, p_pa)[0]
    f_hi = law_eval(law_id, c, hi, p_pa)[0]
    if f_lo > 0.0 or f_hi < 0.0:
        return math.nan
    e = 0.0 if lo < 0.0 < hi else 0.5 * (lo + hi)
    for _ in range(100):
        f, d, _dp, _r = law_eval(law_id, c, e, p_pa)
        if f > 0.0:
            hi = e
        else:
            lo = e
        step = f / d if d > 0.0 else 0.0
        e_new = e - step
        if not (lo < e_new < hi) or d <= 0.0:
            e_new = 0.5 * (lo + hi)
        if abs(e_new - e) < 1e-15 or hi - lo < 1e-15:
            return e_new
        e = e_new
    return e


@njit
def evaluate_many(law_id, c, eps, p_pa, out, region):
    """Evaluate ``law_eval`` over flat arrays: out[0..2] <- F, dF/de, dF/dP; region codes."""
    for i in range(len(eps)):
        f, de, dp, r = law_eval(law_id, c, eps[i], p_pa[i])
        out[0, i], out[1, i], out[2, i], region[i] = f, de, dp, r


#: Pa: where a channel sits at exactly 0 Pa its pressure derivative is taken here.  The
#: McKibben law returns dF/dP = 0 at P = 0 in its elastic region while dF/dP is finite for
#: any P > 0 (F ~ P^x with x ~ 1): pressures cannot go below 0, so the derivative that
#: matters is the right one (at 1 Pa it matches a +50 Pa difference to ~1 %).
P_RIGHT = 1.0


@njit
def law_eval_right(law_id, lc, e, p):
    """``(F, dF/d(strain), dF/dP)`` with the right-hand pressure derivative at 0 Pa (taken at
    :data:`P_RIGHT`): what the variational equations use."""
    f, dfe, dfdp, _r = law_eval(law_id, lc, e, p)
    if p <= 0.0:
        dfdp = law_eval(law_id, lc, e, P_RIGHT)[2]
    return f, dfe, dfdp
