# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Spatial arms in full 3-D: the free bend plane against independent answers (issue 9).

Expected values come from classical solutions (Bisshopp-Drucker elastica, statics of a pure
moment), from a separate scipy-only implementation of the free-plane statics that shares
no kernel code, and from exact symmetries of the ring arm.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve
from test_statics import _elastica

import softarm_model as sm

GRAVITY_DOWN = (0.0, 0.0, -9.81)


# ------------------------------------------------------------------ the 3-D elastica

def _ring_elastica_arm(radius=1e-4, length=0.235, ei=0.05):
    """Six linear-elastic actuators on a ring: isotropic EI = 3 k R^2 (sum cos^2 = 3)."""
    k = ei / (3 * radius ** 2)
    return sm.load_arm({'name': 'ring_elastica', 'planar': False,
                        'actuator_law': {'type': 'linear_elastic', 'stiffness': k},
                        'segments': [{'length': length, 'plates': 2,
                                      'ring': {'radius': radius, 'count': 6}}]}), ei, length


@pytest.mark.parametrize('phi_deg', [0.0, 17.0, 45.0, 100.0, 233.0])
@pytest.mark.parametrize('alpha', [1.0, 5.0])
def test_side_force_in_any_direction_reproduces_bisshopp_drucker(phi_deg, alpha):
    arm, ei, length = _ring_elastica_arm()
    phi = math.radians(phi_deg)
    force = alpha * ei / length ** 2
    d = np.array([math.cos(phi), math.sin(phi), 0.0])
    st = sm.solve(arm, {}, sm.Loads(tip_force=tuple(force * d)), steps=400, tol=1e-12)
    assert st.converged and st.bend_plane == 'free'
    th, dx, z = _elastica(alpha)
    tip = st.tip_position / length
    # The planar elastica test measures 1.4e-6 at 400 steps (axial extensibility ~ alpha
    # R^2/L^2); the 3-D frame integration adds nothing at this resolution.
    assert tip @ d == pytest.approx(dx, abs=1e-5)
    assert tip[2] == pytest.approx(z, abs=1e-5)
    assert abs(tip @ np.array([-d[1], d[0], 0.0])) < 1e-9     # stays in the load plane
    tip_angle = math.atan2(st.tip_rotation[:, 2] @ d, st.tip_rotation[2, 2])
    assert tip_angle == pytest.approx(th, abs=1e-5)


# ------------------------------------------------------------------ the twisting moment

def test_tip_torque_on_straight_arm_is_carried_as_a_twisting_reaction(arms):
    arm = arms['spatial_40mm']
    st = sm.solve(arm, {}, sm.Loads(tip_moment=(0.0, 0.0, 0.01)))
    assert st.converged
    # A pure moment: M' = -lam e_t x F = 0, so every section carries the applied 0.01 N m,
    # and a torsion-rigid straight arm does not move.
    assert np.allclose(st.internal_moment, [0.0, 0.0, 0.01], atol=1e-12)
    assert np.allclose(st.backbone[:, :2], 0.0, atol=1e-12)


def test_tip_torque_on_a_bent_arm_matches_the_applied_moment_everywhere(arms):
    arm = arms['spatial_40mm']
    q = np.array([0.002, -0.001, 0.01])
    st = sm.solve(arm, {'a1': 80e3}, sm.Loads(tip_moment=tuple(q)))
    assert st.converged
    assert np.allclose(st.internal_moment, q, atol=1e-10)    # tol 1e-8 N x L
    fixed = sm.solve(arm, {'a1': 80e3}, sm.Loads(tip_moment=tuple(q)), bend_plane='fixed')
    # The fixed plane keeps the paper's zero base twist: it cannot carry the torque, and
    # says so rather than answer with the torque dropped.
    assert not fixed.converged
    straight = sm.solve(arm, {}, sm.Loads(tip_moment=(0.0, 0.0, 0.01)), bend_plane='fixed')
    assert not straight.converged and straight.status is sm.Status.FIXED_PLANE_TWIST


# --------------------------------------------- an independent free-plane implementation

def _free_plane_scipy(arm, pressures, tip_force, gravity, m0, guess0=(1.0, 0.0, 0.0)):
    """Integrate the free-plane statics from base moment ``m0`` with solve_ivp and a Newton
    solve per section (Eqs. 7, 13-15; torsion-free frames), starting the first section from
    ``guess0`` (lam, kx, ky).  Returns (tip position, tip moment)."""
    seg = arm.segments[0]
    a = seg.positions
    p = np.array([pressures.get(x.channel, 0.0) for x in seg.actuators])
    mu, length = seg.mass / seg.length, seg.length
    f_tip, g = np.asarray(tip_force, float), np.asarray(gravity, float)
    guess = np.array(guess0, float)

    def rhs(s, y):
        r = y[3:12].reshape(3, 3).T             # columns e_x, e_y, e_z
        m = y[12:]
        f = f_tip + mu * (length - s) * g
        n, mx, my = f @ r[:, 2], m @ r[:, 0], m @ r[:, 1]

        def eqs(v):
            ev = arm.law.evaluate(v[0] - 1 - a @ v[1:], p)
            f_, d_ = ev.force, ev.dforce_dstrain
            res = np.array([f_.sum() - n, f_ @ a[:, 0] + my, f_ @ a[:, 1] - mx])
            b = np.column_stack([np.ones(len(a)), -a])        # d strain / d (lam, kx, ky)
            return res, np.vstack([d_ @ b, (d_ * a[:, 0]) @ b, (d_ * a[:, 1]) @ b])
        # Plain Newton with the law's exact slope (a section has one solution near the
        # previous one); fsolve as the fallback.
        v = guess.copy()
        for _ in range(50):
            res, jac = eqs(v)
            if np.abs(res).max() < 1e-13:
                break
            v = v - np.linalg.lstsq(jac, res, rcond=None)[0]   # min-norm where singular
        else:
            v = fsolve(lambda w: eqs(w)[0], guess, fprime=lambda w: eqs(w)[1], xtol=1e-14)
        guess[:] = v
        lam, kx, ky = guess
        dr = np.column_stack([-kx * r[:, 2], -ky * r[:, 2], kx * r[:, 0] + ky * r[:, 1]])
        return np.concatenate([lam * r[:, 2], dr.T.ravel(), -lam * np.cross(r[:, 2], f)])
    y0 = np.concatenate([np.zeros(3), np.eye(3).ravel(), m0])
    sol = solve_ivp(rhs, [0, length], y0, method='DOP853', rtol=1e-11, atol=1e-13,
                    max_step=length / 50)
    return sol.y[:3, -1], sol.y[12:, -1]


@pytest.mark.parametrize('name, pressures, tip_force, gravity', [
    ('spatial_40mm', {'a1': 80e3}, (0.0, 0.01, 0.0), (0.0, 0.0, 0.0)),          # side load
    ('spatial_40mm', {'a3': 60e3}, (0.0, 0.0, 0.0), (-9.81, 0.0, 0.0)),         # horizontal
    ('spatial_40mm', {'a1': 100e3, 'a2': 20e3}, (0.0, 0.0, 0.0), GRAVITY_DOWN),  # dual
    ('spatial_40mm', {'a1': 60e3, 'a5': 30e3}, (0.0, 0.0, -0.29), GRAVITY_DOWN),
    ('planar_30mm', {'right': 60e3}, (0.0, 0.05, 0.0), (0.0, 0.0, 0.0)),   # out of plane
])
def test_independent_scipy_free_plane_statics_confirms_the_equilibrium(
        arms, name, pressures, tip_force, gravity):
    arm = arms[name]
    st = sm.solve(arm, pressures, sm.Loads(tip_force=tip_force, gravity=gravity), steps=240,
                  tol=1e-12)
    assert st.converged and st.bend_plane == 'free'
    tip, m_tip = _free_plane_scipy(arm, pressures, tip_force, gravity, st.internal_moment[0])
    assert np.linalg.norm(m_tip) < 1e-7           # our base moment makes the tip moment-free
    assert np.linalg.norm(tip - st.tip_position) < 1e-6


# ------------------------------------------------------------ one branch per input path

def test_a5_ramp_follows_one_branch_and_matches_the_independent_solver(arms):
    """Issue 9's protocol: own weight + 0.29 N down, a1 = 81.8 kPa, a5 ramped 0 -> 60 kPa."""
    arm = arms['spatial_40mm']
    loads = sm.Loads(gravity=GRAVITY_DOWN, tip_force=(0.0, 0.0, -0.29))
    seq = sm.solve_sequence(arm, [{'a1': 81.8e3, 'a5': p} for p in np.arange(0, 61e3, 2e3)],
                            loads)
    theta = {}
    for st in seq:
        cold = sm.solve(arm, st.pressures, loads)
        assert st.converged and cold.converged and not st.snapped
        # Both converge to tol = 1e-8 N: measured warm-cold distance <= 1e-8 m.
        assert np.linalg.norm(st.tip_position - cold.tip_position) < 1e-7
        assert st.validity.bend_plane_residual < 1e-11
        theta[round(st.pressures[4] / 1e3)] = math.degrees(st.bend_direction[0])
    # And back down from 60 to 0 kPa, warm from the top: the same single branch.
    down = sm.solve_sequence(arm, [{'a1': 81.8e3, 'a5': p} for p in np.arange(60e3, -1, -4e3)],
                             loads, start=seq[-1])
    for st in down:
        cold = sm.solve(arm, st.pressures, loads)
        assert st.converged and not st.snapped and st.start == 'warm'
        assert np.linalg.norm(st.tip_position - cold.tip_position) < 1e-7
    # The independent full-balance solver (values given to 0.1 deg or 1 deg).
    assert theta[12] == pytest.approx(-19.0, abs=0.5)
    assert theta[20] == pytest.approx(-28.0, abs=0.5)
    assert theta[60] == pytest.approx(-54.3, abs=0.1)


def test_side_load_swept_around_the_arm_warm_equals_cold(arms):
    arm = arms['spatial_40mm']
    phis = np.radians(np.arange(0.0, 361.0, 15.0))
    loads = [sm.Loads(gravity=GRAVITY_DOWN, tip_force=(0.1 * math.cos(f), 0.1 * math.sin(f),
                                                       0.0)) for f in phis]
    seq = sm.solve_sequence(arm, [{'a1': 60e3}] * len(loads), loads)
    for st, ld in zip(seq, loads):
        cold = sm.solve(arm, {'a1': 60e3}, ld)
        assert st.converged and cold.converged
        assert np.linalg.norm(st.tip_position - cold.tip_position) < 1e-7


def test_ring_symmetry_rotating_pressures_and_load_rotates_the_shape(arms):
    """Six-fold symmetry: channel k -> k+1 with the load turned by 60 deg turns the arm."""
    arm = arms['spatial_40mm']
    c, s = math.cos(math.pi / 3), math.sin(math.pi / 3)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    f = np.array([0.05, -0.12, -0.1])
    a = sm.solve(arm, {'a1': 70e3, 'a2': 25e3}, sm.Loads(tip_force=tuple(f),
                                                          gravity=GRAVITY_DOWN))
    b = sm.solve(arm, {'a2': 70e3, 'a3': 25e3}, sm.Loads(tip_force=tuple(rz @ f),
                                                          gravity=GRAVITY_DOWN))
    assert a.converged and b.converged
    # Exact in the model; measured 1e-13 m (the grid and the kernels are rotation-covariant).
    assert np.allclose(b.backbone, a.backbone @ rz.T, atol=1e-10)


def test_fixed_plane_reproduces_the_papers_reduced_problem(arms):
    """Fixed mode keeps assumption 4: one bend angle, Eq. 15 at the base only."""
    arm = arms['spatial_40mm']
    loads = sm.Loads(gravity=GRAVITY_DOWN, tip_force=(0.0, 0.0, -0.29))
    fixed = sm.solve(arm, {'a1': 90e3, 'a2': 45e3}, loads, bend_plane='fixed')
    free = sm.solve(arm, {'a1': 90e3, 'a2': 45e3}, loads)
    assert fixed.bend_plane == 'fixed' and free.bend_plane == 'free'
    d = fixed.node_bend_direction
    assert np.ptp(np.where(fixed.s_curvature < 0, d - math.pi, d) % (2 * math.pi)) < 1e-12
    assert np.ptp(free.node_bend_direction) > 1e-3           # the plane turns along s
    assert fixed.segment_bend_direction.shape == (1, 2)


# ------------------------------------------------------ planar arms, out-of-plane loads

def test_out_of_plane_load_on_a_planar_arm_is_solved_in_3d(arms):
    arm = arms['planar_30mm']
    st = sm.solve(arm, {'right': 60e3}, sm.Loads(tip_force=(0.0, 0.05, 0.0)))
    assert st.converged and st.bend_plane == 'free'
    assert st.tip_position[1] > 1e-3 and not st.warnings
    assert st.validity.out_of_plane_load == 0.0
    # In-plane loads keep the 2-D path, where the in-plane state is stable ...
    flat = sm.solve(arm, {'right': 60e3}, sm.Loads(tip_force=(-0.1, 0.0, 0.0)))
    assert flat.bend_plane == 'planar' and flat.stable and not flat.snapped
    # ... and leave it where the arm falls out of its plane (0.3 N compresses the bent
    # arm's soft sideways direction past its buckling load, test_stability).
    fall = sm.solve(arm, {'right': 60e3}, sm.Loads(tip_force=(-0.3, 0.0, 0.0)))
    assert fall.bend_plane == 'free' and fall.snapped and fall.stable
    assert fall.snaps[0].mode == 'out-of-plane'


def test_planar_true_opts_out_of_3d_and_warns(arms):
    import dataclasses
    arm = dataclasses.replace(arms['planar_30mm'], planar_only=True)
    st = sm.solve(arm, {'right': 60e3}, sm.Loads(tip_force=(0.0, 0.05, 0.0)))
    assert st.converged and st.bend_plane == 'planar'
    assert st.validity.out_of_plane_load == pytest.approx(0.05)
    assert any('out-of-plane' in w for w in st.warnings)


# ------------------------------------------------------------------ the kernel interface

def test_output_layout_round_trip(arms):
    from softarm_model._kernels.compile import compile_arm
    from softarm_model._kernels.layout import OUT_FIELDS, out_fields, out_offsets, out_views
    ca = compile_arm(arms['planar_two_segment'], 18)
    n, n_a, n_seg = ca.n_nodes, ca.n_actuators, len(ca.seg_a) - 1
    buf = np.arange(float(ca.n_out))
    v = out_views(buf, out_fields(n, n_a, n_seg))
    assert list(v) == [name for name, _ in OUT_FIELDS]
    assert np.array_equal(np.concatenate([x.ravel() for x in v.values()]), buf)
    assert out_offsets(n, n_a, n_seg)[-1] == ca.n_out
    assert v['rotations'].shape == (n, 3, 3) and v['strains'].shape == (n, n_a)
    # The kernel slices with the same offsets: a solve fills every field of its own.
    st = sm.solve(arms['planar_two_segment'], {'base_right': 50e3},
                  sm.Loads(tip_force=(-0.2, 0, 0)))
    assert np.isfinite(st.backbone).all() and np.isfinite(st.curvature).all()
    assert np.allclose(np.linalg.norm(st.rotations[:, :, 2], axis=1), 1.0)


def test_registry_holds_every_kernel():
    from softarm_model._kernels import jit as _jit
    for name in ('closed_form_sections', 'free_contraction_strain', 'integrate_free',
                 'integrate', 'shoot', 'solve_packed', 'section_solve', 'actuator_pass'):
        assert name in _jit.REGISTRY


def test_narrow_planar_arm_bistability_is_flagged_and_both_answers_are_equilibria(arms):
    """20 mm arm, 0.67 N pulling left, pressure raised under load: two real equilibria."""
    arm = arms['planar_20mm']
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0))
    seq = sm.solve_sequence(arm, [{'right': p} for p in np.arange(0, 101e3, 5e3)], loads,
                            check_branch=True)
    assert all(st.converged for st in seq)
    multiple = [st for st in seq if st.branch == 'multiple']
    unique = [st for st in seq[1:] if st.branch == 'unique']
    assert len(multiple) >= 5 and len(unique) >= 5
    for st in multiple:
        if st.alternate_tip is not None:          # the cold path reached another shape
            assert np.linalg.norm(st.alternate_tip - st.tip_position) > 0.01
    # Each flagged warm state is an equilibrium by the independent scipy integration (refined
    # to 240 steps from the warm state itself, so the reference sees no RK4 error).
    for st in multiple[::3]:
        fine = sm.solve(arm, st.pressures, loads, start=st, steps=240, tol=1e-12)
        # Same branch: 18 vs 240 RK4 steps differ by <= 7e-6 m here (curled states).
        assert np.linalg.norm(fine.tip_position - st.tip_position) < 1e-4
        # Strains reach -0.43 (the arm curls past 180 deg): the reference's plain Newton
        # starts its first section near the answer, from our base section state.
        tip, m_tip = _free_plane_scipy(arm, {'right': st.pressures[1]}, loads.tip_force,
                                       (0, 0, 0), fine.internal_moment[0],
                                       (fine.stretch[0], *fine.curvature[0]))
        # Measured: tip moment <= 2e-9 N m (of a 0.1 N m base moment), tips <= 3e-9 m.
        assert np.linalg.norm(m_tip) < 1e-7
        assert np.linalg.norm(tip - fine.tip_position) < 1e-7


def test_a_followed_branch_that_ends_at_a_fold_snaps_and_is_reported(arms):
    arm = arms['planar_20mm']
    loads = sm.Loads(tip_force=(-0.9, 0.0, 0.0))
    seq = sm.solve_sequence(arm, [{'right': p} for p in np.arange(0, 101e3, 5e3)], loads)
    snaps = [st for st in seq if st.snapped]
    assert snaps and all(st.converged for st in seq)
    st = snaps[0]
    assert any('branch lost' in w for w in st.warnings)
    cold = sm.solve(arm, st.pressures, loads)
    assert np.linalg.norm(cold.tip_position - st.tip_position) < 1e-7


def test_unique_equilibria_are_reported_unique(arms):
    arm = arms['spatial_40mm']
    loads = sm.Loads(gravity=GRAVITY_DOWN, tip_force=(0.0, 0.0, -0.29))
    seq = sm.solve_sequence(arm, [{'a1': 81.8e3, 'a5': p} for p in np.arange(0, 61e3, 6e3)],
                            loads, check_branch=True)
    assert seq[0].branch == 'unchecked' and seq[0].start == 'cold'
    assert all(st.branch == 'unique' and st.start == 'warm' for st in seq[1:])


def test_fixed_plane_is_unchanged_from_release_0_1(arms):
    """Release 0.1 (the paper's fixed plane, before the 3-D kernel) as a separate
    implementation: its answers, recorded by test/data/make_fixed_plane_reference.py."""
    import json

    from conftest import ROOT
    ref = json.loads((ROOT / 'test' / 'data' / 'fixed_plane_release_0_1.json').read_text())
    flipped = 0
    for case in ref['cases']:
        loads = sm.Loads(**{k: tuple(v) for k, v in case['loads'].items()})
        st = sm.solve(arms[case['arm']], case['pressures'], loads, bend_plane='fixed')
        if not st.converged:
            # Release 0.1 "converged" here with a tip torque about the arm axis unbalanced
            # (loads out of the bend plane); the fixed plane now says so instead.
            assert case['converged'] and st.status is sm.Status.FIXED_PLANE_TWIST
            free = sm.solve(arms[case['arm']], case['pressures'], loads)
            assert free.converged
            assert np.linalg.norm(free.tip_position - case['tip']) > 1e-3
            flipped += 1
            continue
        assert case['converged']
        # The same equations; the fixed plane now runs exact Newton (its variational
        # equations), 0.1 ran Broyden, so the two tolerance-limited answers (tol 1e-8 N)
        # differ by 0.1's residual error: measured 4.4e-8 m, 3.3e-7 rad and 2.4e-8 N m
        # (today's answers equal their own tol = 1e-12 solves to 1e-11 m).
        assert np.allclose(st.plate_positions, case['plates'], rtol=0, atol=2e-7)
        assert st.bend_angle[0] == pytest.approx(case['theta_b'], abs=2e-6)
        assert st.validity.bend_plane_residual == pytest.approx(
            case['bend_plane_residual'], abs=1e-7)
    assert flipped == 3        # the side load, the sideways mounting, the 3-D tip force


def test_random_3d_loads_converge_and_meet_the_whole_tip_moment(arms):
    """Twenty seeded scenes with forces, torques and gravity in every direction: all
    converge, the tip moment equals the applied one in all three components (the twist
    included), and the base moment balances every load (independent sum)."""
    from test_fuzz import _base_moment_of_loads
    arm = arms['spatial_40mm']
    rng = np.random.default_rng(11)
    for _ in range(20):
        p = np.zeros(6)
        k = rng.integers(6)
        p[[k, (k + 1) % 6]] = rng.uniform(0, 60e3, 2)
        g = rng.normal(size=3)
        loads = sm.Loads(tip_force=tuple(rng.normal(size=3) * 0.05),
                         tip_moment=tuple(rng.normal(size=3) * 0.004),
                         gravity=tuple(9.81 * g / np.linalg.norm(g)))
        st = sm.solve(arm, p, loads)
        assert st.converged, (p, loads, st.failure)
        # Tip: M(L) = applied moment, to tol (1e-8 N x L = 2.4e-9 N m).
        assert np.allclose(st.internal_moment[-1], loads.tip_moment, atol=1e-8)
        expect = _base_moment_of_loads(arm, st, loads)
        assert np.linalg.norm(st.internal_moment[0] - expect) < 1e-8 + 1e-4 * np.linalg.norm(
            expect)
