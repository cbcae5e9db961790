# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The McKibben characterization of Appendix A: values, continuity, derivatives, domain."""
import math

import numpy as np
import pytest

import softarm_model as sm
from softarm_model._kernels import law as lk
from softarm_model._kernels.law import MK_PE_B, mckibben_eval

LAW = sm.McKibbenLaw()


def test_table_a5_values_at_reference_points():
    # Hand-evaluated from Eqs. A.1-A.5 with Table A.5 (kPa inside).
    e = -0.1
    fc = 265 * e ** 4 + 321 * e ** 3 + 126 * e ** 2 + 21.9 * e
    assert LAW.force(e, 0.0) == pytest.approx(fc, rel=1e-12)
    pfc = 3.46e4 * e ** 4 + 5.99e3 * e ** 3 - 1.03e3 * e ** 2 - 396 * e
    assert LAW.force(e, 80e3) == pytest.approx(1.04 * (0.51 + e) ** 2 * (80 - pfc), rel=1e-12)
    assert LAW.force(0.03, 0.0) == pytest.approx(9e4 * 0.03 ** 3 + 836 * 0.03 ** 2
                                                 + 62.6 * 0.03, rel=1e-12)
    assert LAW.free_contraction_pressure(e) == pytest.approx(1e3 * pfc)


def test_blocked_force_is_continuous_between_ar_and_pe():
    # Corrected Eq. A.6: F_PE(0+, P) = F_AR(0-, P) = k_AR1 k_AR2^2 P.
    for p in (10e3, 50e3, 100e3):
        blocked = 1.04 * 0.51 ** 2 * p / 1e3
        assert LAW.force(-1e-12, p) == pytest.approx(blocked, rel=1e-9)
        assert LAW.force(1e-12, p) == pytest.approx(blocked, rel=1e-9)
    # Eq. A.6 as printed, k_PE,B = sqrt(k_AR1 k_AR2^2) / k_PE1, put into the law: the blocked
    # force then jumps at zero strain by more than 10 N at 100 kPa.
    coeffs = LAW.coefficients.copy()
    coeffs[MK_PE_B] = math.sqrt(1.04 * 0.51 ** 2) / 1.96
    f_pe, _d, _dp, _r = mckibben_eval(coeffs, 1e-12, 100e3)
    f_ar, _d, _dp, _r = mckibben_eval(coeffs, -1e-12, 100e3)
    assert abs(f_pe - f_ar) > 10.0


def _boundaries():
    """(name, strain array, pressure array) crossing each region boundary."""
    p = np.linspace(0.0, 100e3, 41)
    e = np.linspace(-0.44, 0.05, 50)
    pfc_line = [(float(x), float(LAW.free_contraction_pressure(x))) for x in e
                if 0 <= LAW.free_contraction_pressure(x) <= 100e3]
    c = LAW.coefficients
    pcrit_a = [(float(x), 1e3 * (lk.poly_c(c, x)[0] / (0.637 * (0.453 + x) ** 2)
                                 + lk.poly_fc(c, x)[0])) for x in e if -0.274 < x < 0]
    return {
        'zero strain (C|E, AR|PE)': [(0.0, float(v), 'e') for v in p],
        'free contraction line (AR|PC-A)': [(x, v, 'p') for x, v in pfc_line],
        'P_crit (C|PC-A)': [(x, v, 'p') for x, v in pcrit_a if v > 0],
        'eps_limit (PC-A|PC-B)': [(-0.274, float(v), 'e') for v in p],
        'eps_crit (PC-B)': [(-0.303, float(v), 'e') for v in p],
        'P_crit,B (C|PC-B)': [(float(x), 1e3 * c[lk.MK_PCRIT_B], 'p')
                              for x in np.linspace(-0.44, -0.28, 9)],
    }


@pytest.mark.parametrize('name', list(_boundaries()))
def test_continuous_across_every_region_boundary(name):
    d = 1e-9
    for e, p, axis in _boundaries()[name]:
        if axis == 'e':
            f0, f1 = LAW.force(e - d, p), LAW.force(e + d, p)
            slope = abs(LAW.evaluate(e - d, p).dforce_dstrain) + 1.0
            assert abs(f1 - f0) <= 4 * d * slope + 1e-9, (name, e, p)
        else:
            f0, f1 = LAW.force(e, p - d * 1e5), LAW.force(e, p + d * 1e5)
            assert abs(f1 - f0) <= 1e-6, (name, e, p)


def test_law_is_only_c0_at_boundaries():
    # Documented: the derivative jumps at the boundaries (C0, not C1), e.g. at zero strain.
    left = LAW.evaluate(-1e-9, 0.0).dforce_dstrain
    right = LAW.evaluate(1e-9, 0.0).dforce_dstrain
    assert left == pytest.approx(21.9, rel=1e-6) and right == pytest.approx(62.6, rel=1e-6)


def test_fine_grid_has_no_jumps_inside_domain():
    e = np.linspace(-0.44, 0.05, 4901)
    for p in np.linspace(0.0, 100e3, 51):
        f = LAW.force(e, p)
        slope = np.abs(LAW.evaluate(e, p).dforce_dstrain)
        jump = np.abs(np.diff(f)) / (np.maximum(slope[1:], slope[:-1]) + 1.0)
        assert jump.max() < 5 * (e[1] - e[0]), p


@pytest.mark.parametrize('e', [-0.43, -0.35, -0.29, -0.2, -0.12, -0.03, 0.02, 0.045])
@pytest.mark.parametrize('p', [0.0, 5e3, 30e3, 70e3, 99e3])
def test_analytic_partials_match_finite_differences(e, p):
    ev = LAW.evaluate(e, p)
    h = 1e-7
    fd_e = (LAW.force(e + h, p) - LAW.force(e - h, p)) / (2 * h)
    fd_p = (LAW.force(e, p + 1.0) - LAW.force(e, max(p - 1.0, 0.0))) / (1.0 + min(p, 1.0))
    region_same = LAW.evaluate(e + h, p).region == LAW.evaluate(e - h, p).region
    if region_same:
        assert ev.dforce_dstrain == pytest.approx(fd_e, rel=1e-5, abs=1e-6)
    if p > 1.0 and LAW.evaluate(e, p + 1).region == LAW.evaluate(e, p - 1).region:
        assert ev.dforce_dpressure == pytest.approx(fd_p, rel=1e-5, abs=1e-9)


def test_region_classifier_names_each_region():
    cases = {(-0.1, 0.0): 'C', (0.02, 0.0): 'E', (-0.05, 80e3): 'AR', (0.02, 50e3): 'PE',
             (-0.2, 40e3): 'PC-A', (-0.35, 60e3): 'PC-B'}
    for (e, p), name in cases.items():
        assert LAW.region(e, p) == name, (e, p)


def test_domain_flag():
    assert LAW.in_domain(-0.2, 50e3)
    assert not LAW.in_domain(-0.5, 50e3)
    assert not LAW.in_domain(0.06, 50e3)
    assert not LAW.in_domain(-0.1, 100.1e3)
    assert not LAW.in_domain(-0.1, -1.0)


def test_free_contraction_strain_inverts_the_fc_line():
    for p in (10e3, 40e3, 80e3, 100e3):
        e = float(LAW.free_contraction_strain(p))
        assert LAW.free_contraction_pressure(e) == pytest.approx(p, rel=1e-9)
        assert abs(LAW.force(e, p)) < 1e-9
    assert LAW.free_contraction_strain(0.0) == pytest.approx(0.0, abs=1e-12)


def test_linear_law_and_custom_law_protocol():
    lin = sm.LinearElasticLaw(stiffness=40.0, free_strain_per_pa=-1e-6)
    assert lin.force(0.01, 0.0) == pytest.approx(0.4)
    assert lin.free_contraction_strain(50e3) == pytest.approx(-0.05)

    def kern(c, e, p):
        return c[0] * e + c[1] * p, c[0], c[1], 6
    custom = sm.CustomLaw(kern, [40.0, 4e-5], name='lin-custom')
    assert custom.force(0.01, 0.0) == pytest.approx(0.4)
    assert custom.free_contraction_strain(np.array([50e3]))[0] == pytest.approx(-0.05)


def test_yaml_overrides_and_errors():
    law = sm.law_from_mapping({'type': 'mckibben', 'p_max': 120e3, 'eps_limit': -0.27})
    assert law.p_max == 120e3 and law.eps_limit == -0.27
    with pytest.raises(sm.ConfigError, match=r"unknown key 'k_zz'.*allowed"):
        sm.law_from_mapping({'type': 'mckibben', 'k_zz': 1})
    with pytest.raises(sm.ConfigError, match=r"unknown type 'spring'.*linear_elastic"):
        sm.law_from_mapping({'type': 'spring'})
    with pytest.raises(sm.ConfigError, match='k_c'):
        sm.law_from_mapping({'type': 'mckibben', 'k_c': [1, 2]})
    with pytest.raises(sm.ConfigError, match='stiffness'):
        sm.law_from_mapping({'type': 'linear_elastic', 'stiffness': -1})


def test_zero_pressure_zero_strain_is_passive_with_one_sided_slopes():
    # At P = 0 the actuation region (A.3) shrinks to eps = 0; that point belongs to the
    # passive branches around it: F = 0, slope k_C,4 = 21.9 N on the left (A.1) and
    # k_E,3 = 62.6 N on the right (A.2), never A.3's k_AR,1 k_AR,2^2 k_FC,4 = 107 N.
    ev = LAW.evaluate(0.0, 0.0)
    assert float(ev.force) == 0.0
    assert float(ev.dforce_dstrain) == pytest.approx(21.9, rel=1e-12)
    assert sm.REGION_NAMES[int(ev.region)] == 'C'
    right = LAW.evaluate(1e-12, 0.0)
    assert float(right.dforce_dstrain) == pytest.approx(62.6, rel=1e-9)
    left = LAW.evaluate(-1e-12, 0.0)
    assert float(left.dforce_dstrain) == pytest.approx(21.9, rel=1e-9)
    # Any pressure opens the actuation region again at zero strain.
    assert sm.REGION_NAMES[int(LAW.evaluate(0.0, 1.0).region)] == 'AR'
    # The force is continuous as P -> 0+ at every strain (within dF/dP * P of 0 Pa).
    e = np.linspace(-0.2, 0.05, 26)
    for p in (1e-3, 1.0):
        ev0, evp = LAW.evaluate(e, 0.0), LAW.evaluate(e, p)
        assert np.abs(evp.force - ev0.force).max() <= 1.1 * 1.04 * 0.51 ** 2 * p / 1e3
