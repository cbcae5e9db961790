# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The equilibrium solver against classical solutions, the closed forms and the paper's trends."""
import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc

import softarm_model as sm
from conftest import CLOSED_FORM_RTOL, ELASTICA_RTOL, PATH_ATOL
from softarm_model import special_cases as sc

TIP_LEFT = sm.Loads(tip_force=(-0.67, 0.0, 0.0))


def flat(name: str):
    """A bundled planar arm as the paper tested it, lying on its table (``planar: true``:
    in-plane loads, in-plane stability).  Free in space (``planar: auto``) the same arm
    pulled sideways in its plane can fall out of it (``test_stability``)."""
    return dataclasses.replace(sm.load_arm(name), planar_only=True)


# ----------------------------------------------------------------- signs (free body)

def test_pressurized_actuator_bends_toward_it(arms):
    arm = arms['planar_30mm']
    assert sm.solve(arm, {'right': 60e3}).tip_position[0] > 0.05
    assert sm.solve(arm, {'left': 60e3}).tip_position[0] < -0.05


def test_leftward_tip_load_deflects_left(arms):
    st = sm.solve(arms['planar_30mm'], {}, TIP_LEFT)
    assert st.converged and st.tip_position[0] < -0.01


def test_axial_tension_lengthens_and_compression_shortens(arms):
    arm = arms['planar_30mm']
    pull = sm.solve(arm, {}, sm.Loads(tip_force=(0, 0, 1.0)))
    push = sm.solve(arm, {}, sm.Loads(tip_force=(0, 0, -0.5)), allow_unstable=True)
    assert pull.tip_position[2] > arm.length > push.tip_position[2]
    assert np.all(pull.stretch > 1) and np.all(push.stretch < 1)
    # 0.5 N is past the unpressurized arm's Euler loads (test_stability): the straight
    # compressed state is unstable, and the default answer is bent (and shorter still).
    assert pull.stable and push.stable is False
    bent = sm.solve(arm, {}, sm.Loads(tip_force=(0, 0, -0.5)))
    assert bent.stable and bent.snapped and bent.tip_position[2] < push.tip_position[2]


# ----------------------------------------------------------------- closed forms

@pytest.mark.parametrize('width', [20, 30, 40, 50, 60])
@pytest.mark.parametrize('p', [20e3, 60e3, 100e3])
def test_planar_closed_form_eqs_19_21(arms, width, p):
    arm = arms[f'planar_{width}mm']
    cf = sc.planar_two_actuator(arm.law, p, width / 2000)
    for method in ('closed_form', 'constant_curvature', 'shooting'):
        st = sm.solve(arm, {'right': p}, method=method)
        assert st.converged and st.method == method
        assert st.stretch[0] == pytest.approx(cf['lambda_c'], rel=CLOSED_FORM_RTOL)    # Eq. 20
        assert st.base_curvature[0] == pytest.approx(cf['kappa_c'], rel=CLOSED_FORM_RTOL)  # 21
        h, k_na = sm.kinematics.neutral_axis_from_base_curve(st.stretch[0], st.s_curvature[0])
        assert h == pytest.approx(cf['h'], rel=CLOSED_FORM_RTOL)                      # Eq. 19
        assert st.actuator_mask.all() and np.isfinite(st.forces).all()
        assert np.allclose(st.forces, 0.0, atol=1e-8)                                  # Eq. 18


def _three_actuator_arm(radius=0.02):
    return sm.load_arm({'name': 'tri', 'planar': False, 'segments': [
        {'length': 0.2, 'plates': 5, 'ring': {'radius': radius, 'count': 3}}]})


@pytest.mark.parametrize('p1,p3', [(80e3, 0.0), (0.0, 80e3), (50e3, 50e3), (90e3, 30e3),
                                   (20e3, 70e3)])
def test_spatial_closed_form_eqs_26_28(p1, p3):
    arm = _three_actuator_arm()
    cf = sc.spatial_three_actuator(arm.law, p1, p3, 0.02)
    for method, plane in (('closed_form', 'free'), ('constant_curvature', 'fixed'),
                          ('shooting', 'fixed'), ('shooting', 'free')):   # both bend planes
        st = sm.solve(arm, {'a1': p1, 'a3': p3}, method=method, bend_plane=plane)
        assert st.converged
        assert math.cos(st.bend_direction[0] - cf['theta_b']) == pytest.approx(1.0, abs=1e-10)
        assert st.s_curvature[0] == pytest.approx(abs(cf['kappa_na']), rel=CLOSED_FORM_RTOL)
        assert st.stretch[0] == pytest.approx(cf['lambda_c'], rel=CLOSED_FORM_RTOL)


def test_eq27_as_printed_is_misprinted():
    law = sm.McKibbenLaw()
    e1 = e3 = float(law.free_contraction_strain(50e3))
    printed = math.atan(math.sqrt(3) * (e1 + e3) / (e1 - e3 + 1e-300)) - math.pi / 3
    derived = sc.spatial_three_actuator(law, 50e3, 50e3, 0.02)['theta_b']
    assert derived == pytest.approx(-math.pi / 3)      # midway between actuators 1 and 3
    assert abs(printed - derived) > 0.5


# RK4 at 18 steps on this arc: measured 2e-9 m in the fixed plane (one angle integrated) and
# 5e-8 m in the free plane (the whole frame integrated); both fall 16x per doubling of steps.
@pytest.mark.parametrize('bend_plane, atol', [('fixed', 2e-8), ('free', 5e-7)])
def test_constant_curvature_for_any_unloaded_uniform_segment(arms, bend_plane, atol):
    arm = arms['spatial_40mm']
    p = {'a1': 70e3, 'a2': 20e3}
    cc = sm.solve(arm, p)
    sh = sm.solve(arm, p, method='shooting', bend_plane=bend_plane)
    assert cc.method == 'constant_curvature'
    assert np.allclose(cc.s_curvature, cc.s_curvature[0])
    assert np.linalg.norm(cc.tip_position - sh.tip_position) < atol
    fine = sm.solve(arm, p, method='shooting', bend_plane=bend_plane, steps=72)
    assert np.linalg.norm(cc.tip_position - fine.tip_position) < atol / 16 ** 2 * 4


# ----------------------------------------------------------------- the elastica

def _elastica(alpha):
    """Bisshopp & Drucker cantilever, tip load perpendicular: (tip angle, dx/L, z/L)."""
    def f(th):
        k2 = (1 + math.sin(th)) / 2
        return ellipk(k2) - ellipkinc(math.asin(1 / math.sqrt(2 * k2)), k2) - math.sqrt(alpha)
    th = brentq(f, 1e-12, math.pi / 2 - 1e-12, xtol=1e-15)
    k2 = (1 + math.sin(th)) / 2
    phi1 = math.asin(1 / math.sqrt(2 * k2))
    dx = 1 - 2 / math.sqrt(alpha) * (ellipe(k2) - ellipeinc(phi1, k2))
    return th, dx, math.sqrt(2 * math.sin(th) / alpha)


@pytest.mark.parametrize('alpha', [0.5, 1.0, 2.0, 5.0, 10.0])
def test_large_deflection_cantilever_matches_elliptic_integrals(alpha):
    r, length, ei = 1e-4, 0.235, 0.05
    k = ei / (2 * r * r)     # two linear actuators at +-R: EI = 2 k R^2, EA = 2 k
    arm = sm.load_arm({'name': 'elastica', 'actuator_law': {'type': 'linear_elastic',
                                                            'stiffness': k},
                       'segments': [{'length': length, 'plates': 2,
                                     'pair': {'width': 2 * r}}]})
    force = alpha * ei / length ** 2
    st = sm.solve(arm, {}, sm.Loads(tip_force=(force, 0, 0)), steps=400, tol=1e-12)
    th, dx, z = _elastica(alpha)
    assert st.converged
    assert st.tip_position[0] / length == pytest.approx(dx, abs=ELASTICA_RTOL)
    assert st.tip_position[2] / length == pytest.approx(z, abs=ELASTICA_RTOL)
    tip_angle = math.atan2(st.tip_rotation[0, 2], st.tip_rotation[2, 2])
    assert tip_angle == pytest.approx(th, abs=ELASTICA_RTOL)


def test_error_falls_as_resolution_grows(arms):
    arm = arms['planar_30mm']
    ref = sm.solve(arm, {'right': 80e3}, TIP_LEFT, steps=960, tol=1e-12).tip_position
    err = [np.linalg.norm(sm.solve(arm, {'right': 80e3}, TIP_LEFT, steps=n).tip_position - ref)
           for n in (6, 24, 96)]
    assert err[0] > err[1] > err[2]
    assert err[1] < 1e-4          # 0.1 mm at 24 steps


# ----------------------------------------------------------------- paths agree

def test_warm_and_cold_agree_along_a_ramp(arms):
    arm = flat('planar_30mm')
    seq = sm.solve_sequence(arm, [{'right': p} for p in np.linspace(0, 100e3, 11)], TIP_LEFT)
    for st in seq:
        cold = sm.solve(arm, st.pressures, TIP_LEFT)
        assert st.converged and cold.converged
        # Both tolerance-limited (1e-8 N): measured <= 5e-9 m along this ramp.
        assert np.linalg.norm(st.tip_position - cold.tip_position) < 1e-7


def test_warm_start_predictor_learns_the_slope_and_stays_on_the_equilibrium(arms):
    """Warm starts predict the shooting unknowns with a secant slope kept on the state.
    Along a smooth ramp every warm state still equals its cold solve (both tolerance
    limited, as above), the slope approaches d(base moment)/d(pressure) from central
    differences of cold solves (a secant over 100 Pa steps: measured 6e-4 relative; bound
    1e-2), the predicted starts save integrations (measured 1.9 per solve, 2.6 without),
    and a change of load drops the slope (it does not carry over)."""
    arm = flat('planar_30mm')
    path = [{'right': 60e3 + 2000.0 * math.sin(2 * math.pi * i / 150.0)} for i in range(40)]
    seq = sm.solve_sequence(arm, path, TIP_LEFT)
    plain = [sm.solve(arm, p, TIP_LEFT, start=dataclasses.replace(st, unknowns_slope=None))
             for p, st in zip(path[1:], seq[:-1])]
    for st in seq[::8]:
        cold = sm.solve(arm, st.pressures, TIP_LEFT)
        assert np.linalg.norm(st.tip_position - cold.tip_position) < 1e-7
    last = seq[-1]
    assert last.unknowns_slope.shape == (1, 2)
    p0 = last.pressures
    moment = [sm.solve(arm, p0 + [0.0, h], TIP_LEFT).internal_moment[0, 1] for h in (50.0, -50.0)]
    dm_dp = (moment[0] - moment[1]) / 100.0
    assert abs(last.unknowns_slope[0, 1] - dm_dp) < 1e-2 * abs(dm_dp)
    # (The first evaluation carries the stability index's variational equations.)
    assert np.mean([st.evaluations for st in seq[5:]]) <= 2.3
    assert np.mean([st.evaluations for st in plain[5:]]) >= 2.5
    other = sm.solve(arm, path[0], sm.Loads(tip_force=(-0.5, 0.0, 0.0)), start=last)
    assert other.converged and other.unknowns_slope is None


def test_predictor_never_carries_a_solve_onto_another_equilibrium(arms):
    """Found by a hostile-input pass: after large alternating jumps the secant once
    extrapolated onto another equilibrium (6.6 mm from the followed branch) and said
    converged.  The predictor now acts on small steps only (<= 5 % of p_max); a jump gets
    the plain warm start, which loses the branch and re-solves (snapped) or stays on it.
    A non-finite or malformed slope is dropped, never carried on."""
    arm = flat('planar_30mm')
    loads = sm.Loads(tip_force=(0.0, 0.0, -3.0))        # compressive: several equilibria
    rng = np.random.default_rng(3)
    st = None
    for i in range(6):
        p = np.array([rng.uniform(0, 100e3), rng.uniform(0, 30e3)] if i % 2
                     else [rng.uniform(40e3, 100e3), 0.0])
        if st is None:
            st = sm.solve(arm, p, loads)
            continue
        # The branch followed from the previous state in 100 small warm steps.
        path = sm.solve_sequence(arm, [st.pressures + f * (p - st.pressures)
                                       for f in np.linspace(0.01, 1.0, 100)], loads, start=st)
        jump = sm.solve(arm, p, loads, start=st)
        if not jump.converged:
            # 3 N folds the nearly balanced arm past what its actuators carry (strains
            # beyond -0.5, the compressive fit's largest force): no stable state, which
            # the cold solve and the small steps confirm.
            assert jump.status is sm.Status.LOAD_BEYOND_CAPACITY, jump.message
            assert not sm.solve(arm, p, loads).converged and not path[-1].converged
            continue
        if not (jump.snapped or any(s.snapped for s in path)):
            assert np.linalg.norm(jump.tip_position - path[-1].tip_position) < 1e-6
        st = jump
    seq = sm.solve_sequence(arm, [{'right': 60e3 + 100.0 * k} for k in range(4)], TIP_LEFT)
    for bad in (np.full((1, 2), np.nan), np.ones((3, 3)), 'slope', [[1.0, 2.0]]):
        st = sm.solve(arm, {'right': 60.5e3}, TIP_LEFT,
                      start=dataclasses.replace(seq[-1], unknowns_slope=bad))
        cold = sm.solve(arm, {'right': 60.5e3}, TIP_LEFT)
        assert st.converged and np.linalg.norm(st.tip_position - cold.tip_position) < 1e-7
        assert st.unknowns_slope is None or np.isfinite(st.unknowns_slope).all()
    for field, value in (('jacobian', None), ('loads', np.zeros(3)),
                         ('pressures', np.zeros(5))):
        st = sm.solve(arm, {'right': 60.5e3}, TIP_LEFT,
                      start=dataclasses.replace(seq[-1], **{field: value}))
        assert st.converged


def test_cold_3d_solves_follow_the_load_path():
    """A cold solve means pressurize, then load.  Three 3-D scenes from hostile passes where
    a Newton from the cold guess once reached other equilibria and said converged: on the
    first the cold answer must be where a 50-step load ramp at the given pressures ends (an
    unstable one 0.38 m away was returned); on the second and third, where a 400-step
    ramp ends (continuation steps that left the path are halved)."""
    arm = sm.load_arm('planar_40mm')
    p = [7155.261253672574, 10640.450348380336]
    loads = sm.Loads(tip_force=(-0.21571118816248808, 0.1548820099520991,
                                -0.14588982142657111))
    st = sm.solve(arm, p, loads)
    ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=50)
    assert st.converged and ramp.converged
    # Both converged to tol = 1e-8 N on one branch: measured 2e-9 m apart.
    assert np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-7
    arm = sm.load_arm('planar_20mm')
    p = [86513.12613146708, 33719.53419552334]
    loads = sm.Loads(tip_force=(1.0206226191469405, 0.15287074301470294, -0.6319146202503566),
                     gravity=(0.0, 0.0, -9.81))
    st = sm.solve(arm, p, loads, sensitivities=True)
    # The load path passes an imperfect sideways bifurcation at 13.5 % of the load: one
    # 25 % continuation step across it (full Newton steps, 5 iterations) landed on a branch
    # that folds at 90.7 %, and the solve failed.  Short steps there follow the ramp.
    ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=400)
    assert st.converged and st.sensitivities.unstable is False and ramp.converged
    assert np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-7
    # Where a continuation step needed damping but took at most 4 iterations: accepted,
    # it ended 0.13 m from the ramp's end; now the step is halved instead.
    arm = sm.load_arm('planar_40mm')
    p = [0.0, 17017.71301137579]
    loads = sm.Loads(tip_force=(0.5717585150482831, -0.6115147817051502, -0.1358161945333712))
    st = sm.solve(arm, p, loads)
    ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=400)
    assert st.method == 'shooting+continuation' and st.converged and ramp.converged
    assert np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-7


def test_a_step_onto_another_branch_is_not_a_snap():
    """planar_30mm at (80.7, 44.2) kPa under a tip force with a small side component
    (-0.065 N along y): the side force breaks the sideways bifurcation, so the load path
    bends smoothly toward -y.  A first continuation step of half the load once landed on
    the unstable state of the other side (y = +61 mm, index 1), took the index rise for a
    bifurcation and snapped to +y (100 mm).  The bracket's bisection finds a step the
    corrector cannot take there: the step is halved instead and the answer is the end of a
    400-step ramp, on the side the force pushes to; the energy model (independent) finds
    it a stable equilibrium."""
    from energy_model import check_state
    arm = sm.load_arm('planar_30mm')
    p = [80697.5423479185, 44181.01160372165]       # bench/load_path.py scene 163
    loads = sm.Loads(tip_force=(-0.47833627558093017, -0.06481911782231847,
                                -0.4338560432873565))
    st = sm.solve(arm, p, loads)
    ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=400)
    assert st.converged and not st.snapped and st.tip_position[1] < -0.1
    # Both converged to tol = 1e-8 N on one branch.
    assert np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-7
    idx, _rel, dist, ok, _em, _q = check_state(arm, st, loads)
    assert ok and idx == 0 and dist < 1e-3


# Random 3-D scenes (600 drawn, 2026-12-15) where Newton from the cold guess needed damping
# and, accepted so, ended 0.008-0.21 m from where the load path ends, four of the five on
# unstable equilibria by the tip-compliance test.  All five now follow the load (the last
# one's path meets a fold).  The fifth (k = 1) passes the tip-compliance test but its
# shooting Jacobian's determinant is negative (FLIPPED_COLD_SCENES below): it was kept,
# 0.10 m from the ramp's end, before that test.
DAMPED_COLD_SCENES = [
    ('planar_40mm', [66200.03487166186, 22172.89002022189],
     (0.2761967258312756, 0.43047073201583674, -0.29784162463546815), (0.0, 0.0, 0.0)),
    ('planar_20mm', [0.0, 83542.19932517978],
     (-0.868509720919162, 0.19781936196758101, 0.1665018077972646), (0.0, 0.0, -9.81)),
    ('planar_20mm', [0.0, 41192.35510934367],
     (0.057289164326217216, 0.29126679596752675, 0.014579208196247495), (0.0, 0.0, 0.0)),
    ('planar_20mm', [53444.365811891446, 10588.280778466542],
     (0.031788672302296275, 0.4784014538451669, 0.19801877404009524), (0.0, 0.0, 0.0)),
    ('planar_40mm', [0.0, 0.0],
     (0.01972988392170101, 0.02333422487191141, -0.3185571911844861), (0.0, 0.0, -9.81)),
]


@pytest.mark.parametrize('k', range(len(DAMPED_COLD_SCENES)))
def test_3d_cold_newton_that_needed_damping_follows_the_load_instead(k):
    """A cold 3-D Newton that needed damping and reached an unstable equilibrium is not
    taken: the load is followed from the unloaded shape, and the answer is where a 400-step
    load ramp at these pressures ends (or, past a fold on that path, a failure)."""
    name, p, force, gravity = DAMPED_COLD_SCENES[k]
    arm = sm.load_arm(name)
    loads = sm.Loads(tip_force=force, gravity=gravity)
    st = sm.solve(arm, p, loads)
    assert st.method == 'shooting+continuation'
    assert st.converged or k == 4, st.failure
    if st.converged:
        ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=400)
        # Both to tol = 1e-8 N on one branch: measured 2e-10 to 4e-9 m apart.
        assert ramp.converged and np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-7
    else:
        assert st.status is sm.Status.LOAD_BEYOND_CAPACITY, st.message
        assert st.failure == st.message            # the deprecated name, derived


# Random 3-D scenes (600 drawn, 2026-12-15) where Newton from the cold guess took full steps
# to an equilibrium whose shooting Jacobian has a negative determinant, 0.08 and 0.27 m from
# where a 400-step load ramp ends.
FLIPPED_COLD_SCENES = [
    ('spatial_40mm', [73919.86862704332, 53965.955946451795, 0.0, 55110.29073876187,
                      28354.903455152802, 0.0],
     (-0.2014679961996091, -0.17220642435781008, -0.45391603228160227)),
    ('planar_50mm', [83007.35489670576, 0.0],
     (0.30916796745892305, -0.05924350959624755, -0.009369159309268066)),
]


@pytest.mark.parametrize('k', range(len(FLIPPED_COLD_SCENES)))
def test_3d_cold_answer_with_a_flipped_jacobian_follows_the_load_instead(k):
    """A free-plane cold answer under dead loads whose shooting Jacobian has a negative
    determinant (the unloaded arm's is +1) is not taken, even where Newton took full steps:
    the load is followed instead, to where a 400-step load ramp ends.  The premise is
    checked independently: that direct answer (``continuation=False``) is unstable by the
    tip-compliance test of the variational equations, and the answer taken is stable."""
    name, p, force = FLIPPED_COLD_SCENES[k]
    arm = sm.load_arm(name)
    loads = sm.Loads(tip_force=force, gravity=(0.0, 0.0, -9.81))
    direct = sm.solve(arm, p, loads, continuation=False, sensitivities=True)
    assert direct.converged and direct.method == 'shooting'
    assert np.linalg.det(direct.jacobian) < 0 and direct.sensitivities.unstable is True
    st = sm.solve(arm, p, loads, sensitivities=True)
    assert st.converged and st.method == 'shooting+continuation'
    assert np.linalg.det(st.jacobian) > 0 and st.sensitivities.unstable is False
    ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=400)
    # Both to tol = 1e-8 N on one branch: measured 1e-10 and 3e-10 m apart.
    # The bound: tol = 1e-8 N at up to ~10 m/N of tip compliance (a different branch is
    # centimetres away).
    assert ramp.converged and np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-7
    assert np.linalg.norm(direct.tip_position - ramp.tip_position) > 0.05


def test_load_continuation_first_step_stays_on_the_load_path():
    """A nearly unpressurized 20 mm arm under 1.2 N mostly sideways: a first continuation
    step of 25 % of the load once took four full Newton steps onto another branch, which
    folds at 79 % of the load.  The load path itself goes on smoothly (a 400-step ramp, each
    step converging from the previous one); the solve must end where it does.  Its end has
    actuators at -0.49 strain, near the compressive fit's largest force, whose Jacobi
    fields 18 steps do not resolve (an unstable verdict the finer grid and the energy model
    overturn, but the 18-step shooting meets no stable equilibrium past it): on 24 steps."""
    arm = sm.load_arm('planar_20mm')
    p = [0.0, 2470.04]
    loads = sm.Loads(tip_force=(-0.93453, 0.70661, 0.16122), gravity=(0.0, 0.0, -9.81))
    st = sm.solve(arm, p, loads, steps=24)
    assert st.converged and st.method == 'shooting+continuation', st.failure
    ramp = sm.ramp(arm, p, loads, protocol='load_at_pressure', n=400, steps=24)
    # Both to tol = 1e-8 N on one branch: measured 1.4e-9 m apart.
    # The bound: tol = 1e-8 N at up to ~10 m/N of tip compliance (a different branch is
    # centimetres away).
    assert ramp.converged and np.linalg.norm(st.tip_position - ramp.tip_position) < 1e-7


def test_cold_solve_takes_the_direct_step_where_it_contracts_and_is_stable():
    """A cold solve's first step goes the whole way (the cold guess, Newton at full load):
    taken where the corrector contracts and the answer is stable (``method`` 'shooting'),
    followed in steps otherwise.  The direct answer is exact Newton's from the cold guess
    (``allow_unstable``: no stability check, the same Newton) to rounding."""
    for arm, p, loads in ((flat('planar_30mm'), {'right': 80e3}, TIP_LEFT),
                          (sm.load_arm('spatial_40mm'), {'a1': 60e3, 'a5': 30e3},
                           sm.Loads(tip_force=(0.0, 0.0, -0.29), gravity=(0.0, 0.0, -9.81)))):
        st = sm.solve(arm, p, loads)
        assert st.converged and st.method == 'shooting' and st.stable and not st.snapped
        any_ = sm.solve(arm, p, loads, allow_unstable=True)
        # Both within tol = 1e-8 N of one root: ~1e-8 m apart at ~1 m/N compliance.
        assert np.linalg.norm(st.tip_position - any_.tip_position) < 1e-7
    # Upright under its weight and pulled sideways in its plane, the free planar arm's
    # direct answer is unstable (out of its plane): the load is followed instead.
    arm = sm.load_arm('planar_30mm')
    st = sm.solve(arm, {'left': 5e3, 'right': 80e3},
                  sm.Loads(tip_force=(-0.67, 0.0, 0.0), gravity=(0.0, 0.0, -9.81)))
    assert st.method == 'shooting+continuation' and st.snapped and st.stable


def test_cold_solves_keep_within_max_iter():
    """``max_iter`` bounds a cold solve's Newton iterations: without continuation, a budget
    too small is an iteration limit, not an answer after more iterations than allowed."""
    arm = sm.load_arm('planar_30mm')
    p, loads = [63500.65, 1355.06], sm.Loads(gravity=(0.0, 0.0, -9.81))
    full = sm.solve(arm, p, loads)
    assert full.converged
    for max_iter in (1, 2, 5, 29, 30):
        st = sm.solve(arm, p, loads, max_iter=max_iter, continuation=False)
        assert st.iterations <= max_iter
        assert st.converged or st.status is sm.Status.ITERATION_LIMIT


def test_cold_guess_is_the_loads_moment_on_the_unloaded_shape(arms):
    """The cold start's unknowns: the moment of the loads about the base and the cable's
    tip force, on the unloaded shape, computed here by hand (a cable's direction once
    overwrote the moment sum in the guess; the solve still converged, two iterations
    later)."""
    from softarm_model import _paths
    from softarm_model._kernels.compile import compile_arm, compile_loads
    arm = arms['planar_30mm']
    cable = sm.Cable(0.67, (-0.30, 0.0, 0.235))
    loads = sm.Loads(cables=(cable,), tip_force=(0.1, 0.0, -0.2))
    p = sm.pressure_vector(arm, {'right': 80e3})
    tip = sm.solve(arm, p).tip_position
    d = np.subtract(cable.anchor, tip)
    f = 0.67 * d / np.linalg.norm(d)
    moment = np.cross(tip, f + loads.tip_force)
    ca = compile_arm(arm, sm.DEFAULT_STEPS)
    # The solver computes the unloaded shape and the guess inside its shooting call
    # (cold=True): with no Newton iteration allowed, it stops at the guess.
    u = np.full(3, np.nan)
    _paths._shoot(ca, compile_loads(ca, loads), p, _paths._buffers(ca), u, np.zeros((3, 3)),
                  False, 1.0, 1, sm.DEFAULT_TOL, 0, cold=True)
    np.testing.assert_allclose(u, [moment[1], f[0], f[2]], rtol=1e-12, atol=1e-15)


def test_fine_pass_takes_the_exact_jacobian_at_its_first_evaluation(arms):
    """``exact_first``: a start with a Jacobian (e.g. a coarser grid's) replaces it by the exact
    one at its first evaluation; the exact one comes from the cold start's own path (no
    Jacobian given), and the one handed in is off the fine grid's by ~10 %."""
    from softarm_model import _paths
    from softarm_model._kernels.compile import compile_arm, compile_loads
    arm = arms['planar_30mm']
    p = sm.pressure_vector(arm, {'right': 80e3})
    ca = compile_arm(arm, sm.DEFAULT_STEPS)
    cl = compile_loads(ca, TIP_LEFT)
    u0 = sm.solve(arm, p, TIP_LEFT).shooting_unknowns + 1e-3
    exact = np.zeros((1, 1))
    _paths._shoot(ca, cl, p, _paths._buffers(ca), u0.copy(), exact, False, 1.0, 1,
                  sm.DEFAULT_TOL, 0)
    handed = 0.9 * exact
    _paths._shoot(ca, cl, p, _paths._buffers(ca), u0.copy(), handed, True, 1.0, 1,
                  sm.DEFAULT_TOL, 0, exact_first=True)
    assert handed[0, 0] == exact[0, 0] != 0.0
    kept = 0.9 * exact
    _paths._shoot(ca, cl, p, _paths._buffers(ca), u0.copy(), kept, True, 1.0, 1,
                  sm.DEFAULT_TOL, 0)
    assert kept[0, 0] == 0.9 * exact[0, 0]


def test_far_warm_start_still_converges(arms):
    arm = arms['planar_30mm']
    far = sm.solve(arm, {'left': 100e3}, sm.Loads(tip_force=(0.5, 0, 0)))
    st = sm.solve(arm, {'right': 100e3}, TIP_LEFT, start=far, tol=1e-12)
    cold = sm.solve(arm, {'right': 100e3}, TIP_LEFT, tol=1e-12)
    # Both converged to tol = 1e-12 N (at the default 1e-8 N each answer is off by up to
    # ~3e-9 m): the far start reaches the same equilibrium to 8e-14 m (measured).
    assert st.converged and np.linalg.norm(st.tip_position - cold.tip_position) < 1e-11


def test_result_contents(arms):
    arm = flat('planar_two_segment')
    st = sm.solve(arm, {'base_right': 80e3, 'tip_right': 80e3},
                  sm.Loads(tip_force=(-0.88, 0, 0)))
    assert st.converged and st.residual <= sm.DEFAULT_TOL
    assert st.plate_positions.shape == (13, 3) and st.plate_poses.shape == (13, 7)
    assert np.allclose(np.linalg.norm(st.plate_poses[:, 3:], axis=1), 1.0)
    assert np.allclose(st.plate_positions[0], 0.0) and np.allclose(st.plate_poses[0, 3:],
                                                                   [0, 0, 0, 1])
    assert np.array_equal(st.plate_positions[-1], st.tip_position)
    assert st.strains.shape == (len(st.s), 8)
    base_nodes = st.s < arm.segments[0].length - 1e-9
    assert np.isfinite(st.strains).all() and np.isfinite(st.forces).all()    # never NaN
    assert st.actuator_mask[base_nodes, :4].all() and not st.actuator_mask[base_nodes, 4:].any()
    assert np.all(st.forces[base_nodes, 4:] == 0.0)
    assert np.all(st.strains[base_nodes, :4] != 0.0)
    assert set(np.unique(st.region_names[base_nodes, :4])) <= set(sm.REGION_NAMES)
    assert st.validity.in_domain and st.warnings == ()


def test_every_load_kind_is_accepted(arms):
    arm = arms['planar_30mm']
    loads = sm.Loads(tip_force=(-0.2, 0, 0), tip_moment=(0, 0.01, 0),
                     tip_force_local=(-0.1, 0, 0), tip_moment_local=(0, -0.005, 0),
                     gravity=(0, 0, -9.81), cables=(sm.Cable(0.3, (-0.3, 0, 0.2)),),
                     point_forces=(sm.PointForce(3, (-0.1, 0, 0)),),
                     friction=sm.Friction(0.3, (-1, 0, 0)))
    st = sm.solve(arm, {'right': 80e3}, loads)
    assert st.converged and np.all(np.isfinite(st.backbone))
    # The cable pulls the tip toward its anchor: more than without it.
    without = sm.solve(arm, {'right': 80e3}, dataclasses.replace(loads, cables=()))
    assert st.tip_position[0] < without.tip_position[0]


def test_friction_equivalent_load_eq_30(arms):
    arm = flat('planar_two_segment')
    f = sm.Friction(mu=0.3, direction=(-1, 0, 0))
    assert f.tip_force(0.120)[0] == pytest.approx(-0.3 * 0.12 * 9.81 / 2)
    a = sm.solve(arm, {'base_right': 80e3}, sm.Loads(friction=f))
    b = sm.solve(arm, {'base_right': 80e3}, sm.Loads(tip_force=tuple(f.tip_force(arm.mass))))
    assert np.allclose(a.tip_position, b.tip_position, atol=PATH_ATOL)


def test_spatial_bend_direction_follows_pressure_ratio(arms):
    arm = arms['spatial_40mm']
    g = sm.Loads(tip_force=(0, 0, -0.29), gravity=(0, 0, -9.81))
    one = sm.solve(arm, {'a1': 80e3}, g)
    assert one.converged and abs(one.bend_direction[0]) < 1e-6
    both = sm.solve(arm, {'a1': 60e3, 'a2': 60e3}, g)
    assert both.bend_direction[0] == pytest.approx(math.radians(30), abs=1e-6)
    mixed = sm.solve(arm, {'a1': 80e3, 'a2': 30e3}, g)
    assert 0.0 < mixed.bend_direction[0] < math.radians(30)
    # The single-bend-plane assumption (Eq. 15 at s = 0 only): zero residual unloaded, a
    # reported, bounded residual along s under load with unequal pressures.
    assert sm.solve(arm, {'a1': 80e3, 'a2': 30e3}).validity.bend_plane_residual < 1e-10
    fixed = sm.solve(arm, {'a1': 80e3, 'a2': 30e3}, g, bend_plane='fixed')
    base_moment = np.linalg.norm(fixed.internal_moment[0])
    assert 1e-4 < fixed.validity.bend_plane_residual < base_moment
    # The free plane balances Eq. 15 at every section, to the section solve's tolerance
    # (LOCAL_TOL = 1e-10 N on the moment / largest offset: 2e-12 N m on this arm).
    assert mixed.validity.bend_plane_residual < 1e-11


def test_compressed_upright_arm_returns_documented_branch(arms):
    arm = arms['spatial_40mm']
    down = sm.Loads(tip_force=(0, 0, -0.29), gravity=(0, 0, -9.81))
    straight = sm.solve(arm, {}, down)          # default: pure compression branch
    assert straight.converged and np.allclose(straight.tip_position[:2], 0, atol=1e-9)
    # A slightly bent start (imperfection) picks the bending branch and follows it.
    bent = sm.solve(arm, {'a1': 10e3}, down)
    follow = sm.solve_sequence(arm, [{'a1': p} for p in (5e3, 2e3, 0.0)], down, start=bent)
    assert all(s.converged for s in follow)


# ----------------------------------------------------------------- the paper's trends

def test_unloaded_range_of_motion_falls_with_width(arms):
    angle = [sm.solve(arms[f'planar_{w}mm'], {'right': 100e3}).s_curvature[0] for w in
             (20, 30, 40, 50, 60)]
    assert all(a > b for a, b in zip(angle, angle[1:]))


def test_passive_stiffness_rises_with_width(arms):
    passive = [-sm.solve(arms[f'planar_{w}mm'], {}, TIP_LEFT).tip_position[0]
               for w in (20, 30, 40, 50, 60)]
    assert all(a > b for a, b in zip(passive, passive[1:]))


def test_load_resistance_rises_with_width(arms):
    # Opposing tip load ramped at 80 kPa (on the table, as tested) until the followed
    # branch ends: the paper's capacity, the load before the first snap (Section 5).  The
    # 20 mm segment curls past the base line at 80 kPa, where a leftward load assists the
    # bend: left out.
    loads = [sm.Loads(tip_force=(-f, 0, 0)) for f in np.arange(0.0, 3.0, 0.05)]
    capacity = []
    for w in (30, 40, 50, 60):
        seq = sm.solve_sequence(flat(f'planar_{w}mm'), [{'right': 80e3}] * len(loads), loads)
        ok = [s.converged and not s.snapped for s in seq] + [False]
        capacity.append(-loads[ok.index(False) - 1].tip_force[0])
    assert all(a < b for a, b in zip(capacity, capacity[1:])), capacity


def test_independent_scipy_integration_confirms_the_equilibrium(arms):
    """solve_ivp + fsolve per section (no shared kernel code) from our base moment."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import fsolve
    arm = flat('planar_30mm')
    load = np.array([-0.67, 0.0, 0.0])
    st = sm.solve(arm, {'right': 80e3}, sm.Loads(tip_force=tuple(load)), steps=240, tol=1e-12)
    acts = arm.segments[0].actuators
    a = np.array([x.x for x in acts])
    p = np.array([80e3 if x.channel == 'right' else 0.0 for x in acts])
    guess = [1.0, 0.0]

    def rhs(_s, y):
        th, _x, _z, m_y = y
        e_t = np.array([np.sin(th), 0.0, np.cos(th)])
        n = load @ e_t

        def eqs(v):
            f = arm.law.force(v[0] - 1 - a * v[1], p)
            return [f.sum() - n, f @ a + m_y]     # Eqs. 13-14
        guess[:] = fsolve(eqs, guess, xtol=1e-13)
        lam, kap = guess
        return [kap, lam * np.sin(th), lam * np.cos(th), -lam * np.cross(e_t, load)[1]]
    sol = solve_ivp(rhs, [0, arm.length], [0, 0, 0, st.shooting_unknowns[0]], rtol=1e-10,
                    atol=1e-12)
    th, x, z, m_tip = sol.y[:, -1]
    assert abs(m_tip) < 1e-8                    # the tip is moment-free
    assert np.hypot(x - st.tip_position[0], z - st.tip_position[2]) < 1e-7


def test_3d_cold_plain_finish_keeps_within_exact_newtons_iteration_budget():
    """The plain finish converges superlinearly, not quadratically: it may take more
    iterations than exact Newton, so it runs only where the budget has room and for two
    steps at most.  Wherever exact Newton meets a small ``max_iter`` from the cold guess,
    the solve must too (unbounded, it missed a budget of 4 in 25 of 600 random scenes)."""
    from softarm_model import _paths
    from softarm_model._kernels.compile import compile_arm, compile_loads
    rng = np.random.default_rng(11)
    arms = [sm.load_arm(n) for n in ('spatial_40mm', 'planar_20mm', 'planar_40mm')]
    met = 0
    for k in range(150):
        arm = arms[k % 3]
        n = len(arm.channels)
        p = rng.uniform(0.0, arm.law.p_max, n) * (rng.random(n) < 0.7)
        loads = sm.Loads(tip_force=tuple(rng.normal(0.0, 0.4, 3)),
                         gravity=(0.0, 0.0, -9.81) if rng.random() < 0.5 else (0.0, 0.0, 0.0))
        ca = compile_arm(arm, sm.DEFAULT_STEPS, three_d=True)
        cl = compile_loads(ca, loads)
        for max_iter in (4, 5):
            out = _paths._buffers(ca)
            status = _paths._shoot(ca, cl, p, out, np.zeros(3), np.zeros((3, 3)), False, 1.0,
                                   3, sm.DEFAULT_TOL, max_iter, cold=True)[0]
            if status != 0:
                continue
            met += 1
            st = sm.solve(arm, p, loads, max_iter=max_iter, continuation=False)
            assert st.converged and st.iterations <= max_iter, (arm.name, p, loads, max_iter)
    assert met >= 120       # measured: exact Newton met the budget in 134 of 300 runs


def test_small_dense_solve_matches_lapack():
    """``_kernels.newton.solve_small`` (Gaussian elimination with partial pivoting, the shooting
    step) against LAPACK's solve on random systems of the shooting sizes, one that needs
    a row swap, and singular or non-finite ones (refused)."""
    from softarm_model._kernels.newton import solve_small
    rng = np.random.default_rng(7)
    eps = np.finfo(float).eps
    worst = 0.0
    for n in range(1, 7):
        for _ in range(200):
            J = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-3, 3, size=(1, n))
            b = rng.normal(size=n)
            x = np.empty(n)
            assert solve_small(J, b, np.empty((n, n)), x)
            ref = np.linalg.solve(J, b)
            # Both backward stable: they agree to ~cond(J) eps (measured: up to 0.46 of it).
            err = np.linalg.norm(x - ref) / (np.linalg.norm(ref) * np.linalg.cond(J) * eps)
            worst = max(worst, err)
    assert worst < 10.0
    x = np.empty(2)
    assert solve_small(np.array([[0.0, 2.0], [3.0, 1.0]]), np.array([4.0, 5.0]),
                       np.empty((2, 2)), x)
    np.testing.assert_array_equal(x, [1.0, 2.0])
    for bad in ([[1.0, 2.0], [2.0, 4.0]], [[0.0, 0.0], [0.0, 1.0]], [[np.nan, 0.0], [0.0, 1.0]],
                [[np.inf, 0.0], [0.0, 1.0]]):
        assert not solve_small(np.array(bad), np.ones(2), np.empty((2, 2)), np.empty(2))


def test_cold_solve_without_an_unloaded_shape_ends_typed(arms):
    """Pressures with no unloaded shape (a linear law whose free contraction at 96 kPa,
    -0.96, lies past the solver's strain bound -0.95): the fused cold start makes no
    evaluation, and the solve (no load path starts there) ends in a typed failure, not an
    exception."""
    import dataclasses

    from softarm_model import _paths
    from softarm_model._kernels import newton as nw
    from softarm_model._kernels.compile import compile_arm, compile_loads
    arm = dataclasses.replace(arms['planar_30mm'], law=sm.LinearElasticLaw(
        stiffness=30.0, free_strain_per_pa=-1e-5))
    p = sm.pressure_vector(arm, {'right': 96e3})
    ca = compile_arm(arm, sm.DEFAULT_STEPS)
    cl = compile_loads(ca, TIP_LEFT)
    u = np.full(1, np.nan)
    _st, _it, fe, _norm, _node = _paths._shoot(ca, cl, p, _paths._buffers(ca), u,
                                               np.zeros((1, 1)), False, 1.0, 1,
                                               sm.DEFAULT_TOL, 10, cold=True)
    assert fe == 0 and u[0] == 0.0 and _st == nw.SH_LOCAL_FAIL
    st = sm.solve(arm, p, TIP_LEFT)
    assert not st.converged and st.status is sm.Status.NO_SECTION_EQUILIBRIUM
    assert st.message.startswith('no_section_equilibrium')
    assert sm.solve(arm, {'right': 90e3}, TIP_LEFT).converged     # below the bound: fine


@pytest.mark.parametrize('name', ['planar_30mm', 'spatial_40mm'])
def test_unpressurized_arms_carry_loads_out_of_their_plane(name):
    # At exactly 0 Pa every actuator of the straight arm sits at the law's kink between
    # compression (21.9 N) and extension (62.6 N); the section solve must step across it.
    arm = sm.load_arm(name)
    n = len(arm.channels)
    cases = [sm.Loads(tip_force=(0.0, -f, 0.0)) for f in (1e-6, 1e-3, 0.1, 0.3)]
    cases += [sm.Loads(gravity=(0.0, -9.81, 0.0)), sm.Loads(gravity=(-9.81, 0.0, 0.0))]
    for loads in cases:
        tips = []
        for p in (0.0, 1e-6, 1e-3, 1.0):
            st = sm.solve(arm, [p] * n, loads, tol=1e-12)
            assert st.converged, (loads, p, st.failure)
            tips.append(st.tip_position)
        # Continuous in P -> 0+: each actuator's force moves by its blocked force k_AR,1
        # k_AR,2^2 P (0.27 N/kPa), linear in P, so 1e-6 Pa lies 1000 x closer to 0 Pa than
        # 1e-3 Pa (to 10 %; solved to 1e-12 N: at up to 3 m/N of out-of-plane compliance,
        # 3e-12 m of tolerance error).  Measured: 1e-3 Pa moves the tip by up to 1.7e-8 m,
        # 1 Pa (where the blocked force outgrows small loads) by 1.4e-6 to 1.7e-5 m.
        d = [float(np.linalg.norm(t - tips[0])) for t in tips[1:]]
        assert d[0] <= 1.1e-3 * d[1] + 1e-11, d
        assert d[1] < 1e-7, d
        assert d[2] < 1e-4 + 0.01 * float(np.linalg.norm(tips[0] - [0, 0, arm.length])), d


def test_the_branch_check_distance_follows_the_tolerance():
    """Warm (from 95 % of the pressures) and cold answers compared at ``tol``, 20 random
    scenes per tolerance.  The fixed 1e-6 m once flagged 11 and 13 of 20 single-equilibrium
    states 'multiple' at 1e-5 and 1e-4 N.  Oracle: the same pair solved to 1e-11 N:
    within 1e-8 m it is one equilibrium, beyond 1 cm two (the warm path stays on a branch
    the cold path does not reach).  Every state must be flagged as its oracle says."""
    arm = sm.load_arm('planar_30mm')
    rng = np.random.default_rng(1)
    multiple = 0
    for tol in (1e-8, 1e-6, 1e-5, 1e-4):
        unique = 0
        for _ in range(20):
            p = rng.uniform(0, 100e3, 2)
            loads = sm.Loads(tip_force=tuple(rng.uniform(-0.3, 0.3, 3) * [1, 0, 1]),
                             gravity=(0, 0, -9.81))
            prev = sm.solve(arm, p * 0.95, loads, tol=tol)
            st = sm.solve(arm, p, loads, start=prev, tol=tol, check_branch=True)
            warm = sm.solve(arm, p, loads, start=st, tol=1e-11)
            cold = sm.solve(arm, p, loads, tol=1e-11)
            gap = np.linalg.norm(warm.tip_position - cold.tip_position)
            assert gap < 1e-8 or gap > 1e-2, gap            # the oracle is unambiguous
            want = 'unique' if gap < 1e-8 else 'multiple'
            assert st.branch == want, (tol, p, loads, gap)
            unique += want == 'unique'
            multiple += want == 'multiple'
        assert unique >= 15, (tol, unique)
    assert multiple >= 3          # measured 6 of 80: both outcomes are exercised


def test_branch_distance_is_the_tolerance_bound_of_the_tip():
    """sqrt(3) tol (|C_F| + L |C_RF|), x2 answers x BRANCH_MARGIN, from the state's own
    compliance, in-plane blocks for a state solved in its plane (its residuals are in-plane
    only; the out-of-plane compliance is 15x larger and once inflated the bound so).
    Independent compliance: central differences of the tip position and of its in-plane
    angle in the in-plane tip force (to ~1e-6 relative)."""
    from softarm_model import statics
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(0.1, 0.0, -0.05))
    p = [20e3, 60e3]
    st = sm.solve(arm, p, loads, tol=1e-12)
    assert st.bend_plane == 'planar'
    h, c, c_rf = 1e-4, np.zeros((2, 2)), np.zeros(2)
    for j, axis in enumerate((0, 2)):
        tips, angles = [], []
        for sign in (1, -1):
            f = np.array(loads.tip_force)
            f[axis] += sign * h
            s = sm.solve(arm, p, sm.Loads(tip_force=tuple(f)), start=st, tol=1e-12)
            r = s.tip_rotation
            tips.append(s.tip_position[[0, 2]])
            angles.append(math.atan2(r[0, 2], r[2, 2]))       # about y
        c[:, j] = (tips[0] - tips[1]) / (2 * h)
        c_rf[j] = (angles[0] - angles[1]) / (2 * h)
    d = sm.branch_distance(arm, st, loads, tol=1e-6)
    want = statics.BRANCH_MARGIN * 2 * math.sqrt(3) * 1e-6 * (
        np.linalg.norm(c, 2) + arm.length * np.linalg.norm(c_rf))
    assert d == pytest.approx(want, rel=1e-4)


def test_a_warm_step_with_a_cable_follows_its_inputs_to_the_end():
    """A warm step whose inputs are followed along a path (a sideways tip force changes
    under a cable): the path's slope in t at its end was a forward difference past t = 1,
    where the cable's tension extrapolates below zero, and the solve raised InputError
    ("Cable.tension ... got -6.7e-07").  Now it converges where a cold solve does (two
    paths to one equilibrium; measured 7.5e-11 m apart)."""
    arm = sm.load_arm('planar_30mm')
    cab = (sm.Cable(0.67, (-0.3, 0.0, 0.235)),)
    p = [0.0, 38e3]
    a = sm.Loads(tip_force=(-0.134029764753536, 0.00040315643058304535, 0.01877804958383363),
                 cables=cab)
    b = sm.Loads(tip_force=(-0.13634616823955706, 0.002298874512618708, 0.026609014682594214),
                 cables=cab)
    start = sm.solve(arm, p, a)
    assert start.converged and start.bend_plane == 'free'
    warm = sm.solve(arm, p, b, start=start)
    cold = sm.solve(arm, p, b)
    assert warm.converged and cold.converged
    np.testing.assert_allclose(warm.tip_position, cold.tip_position, atol=1e-8)
