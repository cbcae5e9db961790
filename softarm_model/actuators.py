# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Actuator force laws F(strain, pressure): the paper's McKibben characterization and more.

A law is a frozen dataclass that names a scalar kernel (``law_id``) and packs its
coefficients into ``coefficients``; the solver evaluates the kernel, the methods here
evaluate it on arrays.  Units at this interface: strain dimensionless (positive in
extension), pressure in Pa, force in N (tension positive).

Plugging in another actuator (the paper's "library of actuator characterizations"):
write a scalar kernel ``kernel(c, strain, pressure_pa) -> (F, dF/dstrain, dF/dP, region)``
in numba's Python subset and subclass :class:`CustomLaw` with it (see its docstring).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ._kernels import entry as en
from ._kernels import layout as kl
from ._types import ArrayLike
from .errors import ConfigError

__all__ = ['ActuatorLaw', 'McKibbenLaw', 'LinearElasticLaw', 'CustomLaw', 'LawEvaluation',
           'REGION_NAMES', 'law_from_mapping']

REGION_NAMES = kl.REGION_NAMES


class LawEvaluation(NamedTuple):
    """Arrays from :meth:`ActuatorLaw.evaluate` (all broadcast to one shape)."""

    force: np.ndarray             # N, tension positive
    dforce_dstrain: np.ndarray    # N per unit strain
    dforce_dpressure: np.ndarray  # N/Pa
    region: np.ndarray            # int codes, names in REGION_NAMES


class ActuatorLaw:
    """Base of all laws: array evaluation of the scalar kernel, domain checks."""

    law_id: int = -1
    name: str = 'law'
    p_max: float = math.inf               # Pa, highest characterized pressure
    strain_domain: tuple = (-math.inf, math.inf)   # characterized strains
    solver_strain_bounds: tuple = (-0.95, 5.0)     # the solver never leaves these
    _c: np.ndarray                  # packed coefficients (set by each law's __post_init__)
    force_scale: float              # F -> s F (a lab's calibration; 1: the published law)

    @property
    def coefficients(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def kernel(self) -> Callable:
        """Return the scalar kernel ``(c, strain, pressure_pa) -> (F, dF/de, dF/dP, region)``."""
        return {kl.LAW_MCKIBBEN: en.mckibben_eval, kl.LAW_LINEAR: en.linear_eval}[self.law_id]

    def evaluate(self, strain: ArrayLike, pressure: ArrayLike) -> LawEvaluation:
        """Force, analytic partial derivatives and region at ``strain`` and ``pressure`` [Pa]."""
        e, p = np.broadcast_arrays(np.asarray(strain, float), np.asarray(pressure, float))
        ef, pf = np.ascontiguousarray(e).ravel(), np.ascontiguousarray(p).ravel()
        out = np.empty((3, ef.size))
        reg = np.empty(ef.size, dtype=np.int64)
        c = self.coefficients
        if self.law_id in (kl.LAW_MCKIBBEN, kl.LAW_LINEAR):
            en.evaluate_many(self.law_id, c, ef, pf, out, reg)
        else:
            kern = self.kernel()
            for i in range(ef.size):
                out[0, i], out[1, i], out[2, i], reg[i] = kern(c, ef[i], pf[i])
        sh = e.shape
        return LawEvaluation(out[0].reshape(sh), out[1].reshape(sh), out[2].reshape(sh),
                             reg.reshape(sh))

    def force(self, strain: ArrayLike, pressure: ArrayLike) -> np.ndarray:
        """Actuator force [N] (tension positive) at ``strain`` and ``pressure`` [Pa]."""
        return self.evaluate(strain, pressure).force

    def region(self, strain: ArrayLike, pressure: ArrayLike) -> np.ndarray:
        """Region names (Appendix A) at ``strain`` and ``pressure`` [Pa]."""
        return np.asarray(REGION_NAMES, dtype=object)[self.evaluate(strain, pressure).region]

    def in_domain(self, strain: ArrayLike, pressure: ArrayLike) -> np.ndarray:
        """True where (strain, pressure) lies inside the characterized domain."""
        e, p = np.asarray(strain, float), np.asarray(pressure, float)
        lo, hi = self.strain_domain
        return (e >= lo) & (e <= hi) & (p >= 0.0) & (p <= self.p_max)

    def free_contraction_strain(self, pressure: ArrayLike) -> np.ndarray:
        """Strain of zero force at ``pressure`` [Pa] (the free-contraction line, inverted)."""
        lo, hi = self.solver_strain_bounds
        c = self.coefficients
        kern_id = self.law_id
        p = np.asarray(pressure, float)
        out = np.array([en.free_contraction_strain(kern_id, c, float(v), lo, hi)
                        for v in p.ravel()])
        return out.reshape(p.shape)


def _tuple_field(default):
    return field(default=tuple(default))


@dataclass(frozen=True)
class McKibbenLaw(ActuatorLaw):
    """McKibben characterization of Appendix A, Table A.5 coefficients by default.

    Fit forms A.1-A.13 in kPa.  Two boundary constants are derived from continuity rather
    than taken as printed: ``k_PE,B = sqrt(k_AR,1 k_AR,2^2 / k_PE,1)`` (Eq. A.6 as printed
    misses the division under the root) and PC-B's ``P_crit`` is the PC-A critical pressure
    (A.9) at ``eps_limit``, a constant.  The law is C0 at every region boundary.
    ``force_scale`` multiplies the force (a lab's actuators against the published batch:
    fitted by ``softarm-calibrate --fit law``); it leaves the free-contraction strain as is.
    """

    k_c: tuple = _tuple_field((265.0, 321.0, 126.0, 21.9))
    k_e: tuple = _tuple_field((9.00e4, 836.0, 62.6))
    k_ar: tuple = _tuple_field((1.04, 0.51))
    k_fc: tuple = _tuple_field((3.46e4, 5.99e3, -1.03e3, -396.0))
    k_pe: tuple = _tuple_field((1.96, -3.17, 4.23))
    k_pc_a: tuple = _tuple_field((0.637, 0.453))
    k_pc_b: float = 3.70
    eps_limit: float = -0.274
    eps_crit: float = -0.303
    p_max: float = 100e3
    strain_domain: tuple = (-0.44, 0.05)
    name: str = 'mckibben_table_a5'
    force_scale: float = 1.0
    law_id: int = field(default=kl.LAW_MCKIBBEN, init=False)

    def __post_init__(self):
        for key, n in (('k_c', 4), ('k_e', 3), ('k_ar', 2), ('k_fc', 4), ('k_pe', 3),
                       ('k_pc_a', 2)):
            val = tuple(float(v) for v in getattr(self, key))
            if len(val) != n or not all(math.isfinite(v) for v in val):
                raise ConfigError(f'needs {n} finite numbers, got {getattr(self, key)!r}',
                                  key=f'actuator_law.{key}')
            object.__setattr__(self, key, val)
        if not self.eps_crit < self.eps_limit < 0.0:
            raise ConfigError(f'need eps_crit < eps_limit < 0, got eps_crit={self.eps_crit}, '
                              f'eps_limit={self.eps_limit}', key='actuator_law.eps_limit')
        if not self.p_max > 0.0:
            raise ConfigError(f'must be > 0 Pa, got {self.p_max}', key='actuator_law.p_max')
        c = np.zeros(kl.MK_SIZE)
        c[kl.MK_C:kl.MK_C + 4] = self.k_c
        c[kl.MK_E:kl.MK_E + 3] = self.k_e
        c[kl.MK_AR:kl.MK_AR + 2] = self.k_ar
        c[kl.MK_FC:kl.MK_FC + 4] = self.k_fc
        c[kl.MK_PE:kl.MK_PE + 3] = self.k_pe
        c[kl.MK_PCA:kl.MK_PCA + 2] = self.k_pc_a
        c[kl.MK_PCB1] = self.k_pc_b
        if not (isinstance(self.force_scale, (int, float)) and not isinstance(
                self.force_scale, bool) and 0.2 <= self.force_scale <= 5.0):
            raise ConfigError(f'must be a number in [0.2, 5] (a scale on the actuator force),'
                              f' got {self.force_scale!r}', key='actuator_law.force_scale')
        c[kl.MK_SCALE] = float(self.force_scale)
        c[kl.MK_EPS_LIMIT] = self.eps_limit
        c[kl.MK_EPS_CRIT] = self.eps_crit
        k_ar1, k_ar2 = self.k_ar
        c[kl.MK_PE_B] = math.sqrt(k_ar1 * k_ar2 ** 2 / self.k_pe[0])
        k_a1, k_a2 = self.k_pc_a
        d_lim = k_a1 * (k_a2 + self.eps_limit) ** 2
        c[kl.MK_PCB_B] = d_lim / (self.eps_limit - self.eps_crit) ** 2
        fc_lim = en.poly_c(c, self.eps_limit)[0]
        c[kl.MK_PCRIT_B] = fc_lim / d_lim + en.poly_fc(c, self.eps_limit)[0]
        c.setflags(write=False)
        object.__setattr__(self, '_c', c)
        object.__setattr__(self, 'solver_strain_bounds', (self._passive_turnover(), 0.25))

    @property
    def coefficients(self) -> np.ndarray:
        """Packed kernel coefficients (read-only), layout ``_kernels.law.MK_*``."""
        return self._c

    def _passive_turnover(self) -> float:
        """Most compressive strain before F_C (A.1) stops being monotone (solver bound)."""
        e = self.strain_domain[0]
        while e > -0.99 and en.poly_c(self._c, e - 0.01)[1] > 0.0:
            e -= 0.01
        return e

    def free_contraction_pressure(self, strain: ArrayLike) -> np.ndarray:
        """P_FC(strain) of Eq. A.4, in Pa."""
        e = np.asarray(strain, float)
        a = self.k_fc
        return 1e3 * (((a[0] * e + a[1]) * e + a[2]) * e * e + a[3] * e)


@dataclass(frozen=True)
class LinearElasticLaw(ActuatorLaw):
    """Linear-elastic actuator ``F = k (strain - c_p P)`` for classical checks.

    ``stiffness`` k in N per unit strain; ``free_strain_per_pa`` c_p in 1/Pa (negative for a
    contracting actuator, 0 for a passive elastic rod).
    """

    stiffness: float = 30.0
    free_strain_per_pa: float = 0.0
    p_max: float = math.inf
    name: str = 'linear_elastic'
    force_scale: float = 1.0
    law_id: int = field(default=kl.LAW_LINEAR, init=False)

    def __post_init__(self):
        if not (math.isfinite(self.stiffness) and self.stiffness > 0.0):
            raise ConfigError(f'must be a finite number > 0 N, got {self.stiffness!r}',
                              key='actuator_law.stiffness')
        if not math.isfinite(self.free_strain_per_pa):
            raise ConfigError(f'must be finite, got {self.free_strain_per_pa!r}',
                              key='actuator_law.free_strain_per_pa')
        if not (isinstance(self.force_scale, (int, float)) and not isinstance(
                self.force_scale, bool) and 0.2 <= self.force_scale <= 5.0):
            raise ConfigError(f'must be a number in [0.2, 5] (a scale on the actuator force),'
                              f' got {self.force_scale!r}', key='actuator_law.force_scale')
        c = np.array([self.stiffness * self.force_scale, self.free_strain_per_pa])
        c.setflags(write=False)
        object.__setattr__(self, '_c', c)

    @property
    def coefficients(self) -> np.ndarray:
        """``[k, c_p]`` (read-only)."""
        return self._c


class CustomLaw(ActuatorLaw):
    """Base for user laws: a numba-subset scalar kernel plus a coefficient vector.

    Example::

        def tanh_kernel(c, e, p):          # F = c0 tanh(e / c1) - c2 p
            t = math.tanh(e / c[1])
            return c[0] * t - c[2] * p, c[0] * (1 - t * t) / c[1], -c[2], 6

        law = CustomLaw(tanh_kernel, [20.0, 0.1, 1e-4], name='tanh', p_max=1e5)

    The solver compiles its kernels once per kernel function.
    """

    def __init__(self, kernel: Callable, coefficients, *, name: str = 'custom',
                 p_max: float = math.inf, strain_domain=(-math.inf, math.inf),
                 solver_strain_bounds=(-0.95, 5.0)):
        self._kernel = kernel
        self._c = np.asarray(coefficients, float).copy()
        self._c.setflags(write=False)
        self.name, self.p_max = name, float(p_max)
        self.strain_domain = tuple(strain_domain)
        self.solver_strain_bounds = tuple(solver_strain_bounds)
        self.law_id = 100

    @property
    def coefficients(self) -> np.ndarray:
        """The user's coefficient vector (read-only)."""
        return self._c

    def kernel(self) -> Callable:
        """Return the user's scalar kernel."""
        return self._kernel

    def free_contraction_strain(self, pressure: ArrayLike) -> np.ndarray:
        """Strain of zero force at ``pressure`` [Pa] (bisection on the user kernel)."""
        from scipy.optimize import brentq
        lo, hi = self.solver_strain_bounds
        f = self._kernel
        out = []
        for p in np.ravel(pressure):
            try:
                out.append(brentq(lambda e: f(self._c, e, float(p))[0], lo, hi, xtol=1e-15))
            except ValueError:
                out.append(math.nan)
        return np.asarray(out).reshape(np.shape(pressure))


_LAW_TYPES = {'mckibben': McKibbenLaw, 'linear_elastic': LinearElasticLaw}


def law_from_mapping(spec: Mapping[str, Any] | None, *,
                     source: str = '<mapping>') -> ActuatorLaw:
    """Build a law from ``{type: mckibben, ...overrides}`` or ``{type: linear_elastic, ...}``."""
    spec = dict(spec or {'type': 'mckibben'})
    kind = spec.pop('type', 'mckibben')
    if kind not in _LAW_TYPES:
        raise ConfigError(f'unknown type {kind!r}; allowed: {sorted(_LAW_TYPES)}',
                          source=source, key='actuator_law.type')
    cls = _LAW_TYPES[kind]
    allowed = sorted(f.name for f in dataclasses.fields(cls) if f.init)
    for key in spec:
        if key not in allowed:
            raise ConfigError(f'unknown key {key!r} for type {kind}; allowed: {allowed}',
                              source=source, key=f'actuator_law.{key}')
    try:
        return cls(**spec)
    except ConfigError as err:
        raise ConfigError(err.detail, source=source, key=err.key) from err
    except (TypeError, ValueError) as err:
        raise ConfigError(str(err), source=source, key='actuator_law') from err
