# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Exact sensitivities and tip uncertainty (issue 12).

The variational Jacobians are checked against central differences of ``solve`` (steps of
10 Pa and 1e-5 N, solved to 1e-12 N; at those steps the finite differences themselves are
good to ~1e-7 relative where the law is smooth), at every path and arm kind, and the
first-order covariance against a 2,000-sample Monte Carlo of ``solve``.
"""
import dataclasses

import numpy as np
import pytest

import softarm_model as sm
from softarm_model.sensitivity import _finite_difference

G = (0.0, 0.0, -9.81)
STEPS, TOL = sm.DEFAULT_STEPS, sm.DEFAULT_TOL


def _rel(a, b):
    return float(np.abs(np.asarray(a) - b).max() / np.abs(b).max())


def _fd(arm, state, loads, steps=STEPS):
    return _finite_difference(arm, state, loads, steps=steps, tol=1e-12)


# Spatial arm, free bend plane: the variational kernel and the finite differences run the
# same discretization, so they agree to the finite differences' own error (measured
# 1e-7 to 3e-7; bound 1e-5).
@pytest.mark.parametrize('loads', [
    sm.Loads(gravity=G, tip_force=(0.0, 0.0, -0.29)),
    sm.Loads(gravity=G, cables=(sm.Cable(0.3, (0.3, 0.1, 0.0)),)),
    sm.Loads(gravity=G, tip_force_local=(0.05, 0.02, 0.0), tip_moment=(0.0, 0.0, 0.003)),
], ids=['tip_weight', 'cable', 'follower_and_torque'])
def test_spatial_free_plane_jacobians_match_finite_differences(loads):
    arm = sm.load_arm('spatial_40mm')
    st = sm.solve(arm, [60e3, 20e3, 20e3, 20e3, 30e3, 20e3], loads, sensitivities=True)
    s, fd = st.sensitivities, _fd(arm, st, loads)
    assert s.method == 'variational' and not s.one_sided and st.bend_plane == 'free'
    assert st.tip_jacobian.shape == (3, 6) and st.plate_jacobian.shape == (arm.n_plates, 3, 6)
    assert st.tip_force_jacobian.shape == (3, 3)
    for got, want in ((s.plates, fd.plates), (s.plates_force, fd.plates_force),
                      (s.tip_rotation, fd.tip_rotation),
                      (s.tip_rotation_force, fd.tip_rotation_force)):
        assert _rel(got, want) < 1e-5
    # The tip rotation once more, independently of the module's frame-to-rotation-vector
    # conversion: scipy's rotation vector of R(p + h) R(p - h)^T / 2h, channel a1
    # (measured 3e-8 to 7e-8 relative; bound 1e-5).  The check above shares that
    # conversion with the finite differences, so a sign error in it would pass there.
    from scipy.spatial.transform import Rotation
    p0 = np.array([60e3, 20e3, 20e3, 20e3, 30e3, 20e3])
    up, dn = (sm.solve(arm, p0 + [sign * 10.0, 0, 0, 0, 0, 0], loads, start=st, tol=1e-12)
              for sign in (1.0, -1.0))
    rotvec = Rotation.from_matrix(up.tip_rotation @ dn.tip_rotation.T).as_rotvec() / 20.0
    assert _rel(s.tip_rotation[:, 0], rotvec) < 1e-5


@pytest.mark.parametrize('steps', [9, 18, 36])
def test_planar_kernel_jacobians_match_its_own_finite_differences(steps):
    """A planar state is linearized by the planar kernel that solved it (its own variational
    equations), so its Jacobians are the derivatives of that discrete solution at any step
    count: against central differences of solve, measured 1.5e-7 to 2e-7 (pressures and
    the in-plane force columns); bound 1e-5.  The linearization point is the state itself."""
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0))
    st = sm.solve(arm, [5e3, 80e3], loads, steps=steps, sensitivities=True)
    s, fd = st.sensitivities, _fd(arm, st, loads, steps)
    assert s.method == 'variational' and st.bend_plane == 'planar' and s.tip_offset == 0.0
    assert _rel(s.plates, fd.plates) < 1e-5
    assert _rel(s.plates_force[:, :, [0, 2]], fd.plates_force[:, :, [0, 2]]) < 1e-5
    assert _rel(s.tip_rotation, fd.tip_rotation) < 1e-5


def test_planar_and_3d_kernels_linearize_alike_up_to_discretization():
    """Two implementations of the variational equations (planar ``_kernels.tangent_planar`` and 3-D
    ``_kernels.tangent_free``, no shared tangent code) linearize the same planar equilibrium; they
    discretize differently, so their Jacobians differ by an error that must fall at RK4's
    order (measured 1.5e-4, 1.3e-5, 2.6e-7 at 9, 18, 36 steps; required at least 8x per
    doubling and < 1e-4 at 18)."""
    from softarm_model._kernels.compile import compile_arm, compile_loads
    from softarm_model.sensitivity import _linearize
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0))
    errs = []
    for steps in (9, 18, 36):
        st = sm.solve(arm, [5e3, 80e3], loads, steps=steps, sensitivities=True)
        ca = compile_arm(arm, steps, three_d=True)
        nodes = _linearize(ca, compile_loads(ca, loads), 3, st, st.pressures, 1e-12, 2,
                           (0, 2))[0]
        s = st.sensitivities
        errs.append(max(_rel(s.plates, nodes[ca.plate_index, 0:3, :2]),
                        _rel(s.plates_force[:, :, [0, 2]], nodes[ca.plate_index, 0:3, 2:])))
    assert errs[1] < 1e-4 and errs[0] > 8 * errs[1] and errs[1] > 8 * errs[2], errs


def test_planar_out_of_plane_compliance_matches_the_3d_solve():
    """The y column of a planar arm's tip-force Jacobian is the 3-D compliance: compared
    with differences of 3-D solves around a state given a 1e-9 N side load (so that the
    probes warm-start on the same branch; the side load changes the answer by < 1e-9)."""
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0))
    st = sm.solve(arm, [5e3, 80e3], loads, sensitivities=True)
    side = dataclasses.replace(loads, tip_force=(-0.67, 1e-9, 0.0))
    s3 = sm.solve(arm, [5e3, 80e3], side)
    assert s3.bend_plane == 'free'
    fd = _fd(arm, s3, side)
    assert _rel(st.tip_force_jacobian[:, 1], fd.tip_force[:, 1]) < 1e-5
    assert st.tip_force_jacobian[1, 1] > 0.5          # ~1.15 m/N sideways, not zero


def _beam_column_compliance(ei, length, force, stretch):
    """Lateral tip compliance [m/N] of an extensible cantilever column under the axial
    compression ``force`` [N] (small deflection, shear-free; ``stretch`` its axial stretch,
    bending stiffness ``ei`` [N m^2] per reference length): theta'' + k^2 theta =
    -k^2 F / P with k^2 = stretch P / EI gives y_tip = stretch^2 F (tan kL - kL) / (k^3 EI),
    positive below Euler's load pi^2 EI / (4 L^2) and negative above it."""
    k = np.sqrt(stretch * force / ei)
    return stretch ** 2 * (np.tan(k * length) - k * length) / (k ** 3 * ei)


@pytest.mark.parametrize('fraction', [0.7, 1.3, 2.0])
def test_compliance_is_the_beam_column_solution_and_buckling_is_flagged(fraction):
    """A straight arm of linear-elastic actuators under axial compression: both tip
    compliances are the classical beam-column ones (EI = k sum a^2 about each axis), the
    out-of-plane one from the 3-D kernel, the in-plane one from the planar kernel.  Past the
    out-of-plane Euler load the in-plane equilibrium is unstable: the state says so."""
    base = sm.load_arm('planar_30mm')
    k = 400.0
    arm = dataclasses.replace(base, law=sm.LinearElasticLaw(k, -2e-6))
    acts = arm.segments[0].actuators
    ei_y = k * sum(a.y ** 2 for a in acts)
    ei_x = k * sum(a.x ** 2 for a in acts)
    force = fraction * np.pi ** 2 * ei_y / (4.0 * arm.length ** 2)
    st = sm.solve(arm, [0.0, 0.0], sm.Loads(tip_force=(0.0, 0.0, -force)), sensitivities=True,
                  allow_unstable=True)
    assert st.converged and np.allclose(st.tip_position[:2], 0.0)
    # The conjugate-point count sees the same buckling (past the out-of-plane Euler
    # load, below the in-plane one: ei_x / ei_y = 18).
    assert st.stability_index == (1 if fraction > 1.0 else 0)
    assert st.stability.out_of_plane == st.stability_index and st.stability.in_plane == 0
    c = st.tip_force_jacobian
    lam = st.stretch[0]
    # RK4 at 18 steps: measured 1.9e-6 to 4.9e-6 from the closed form (1.2e-7 at 36).
    assert abs(c[1, 1] / _beam_column_compliance(ei_y, arm.length, force, lam) - 1) < 1e-4
    assert abs(c[0, 0] / _beam_column_compliance(ei_x, arm.length, force, lam) - 1) < 1e-4
    assert st.sensitivities.unstable is (fraction > 1.0)
    assert any('buckles sideways' in w for w in st.warnings) is (fraction > 1.0)
    if fraction > 1.0:
        assert st.sensitivities.tip_compliance_min == pytest.approx(c[1, 1], rel=1e-9)


@pytest.mark.parametrize('name, p, loads, plane', [
    ('planar_30mm', [5e3, 80e3], sm.Loads(tip_force=(-0.67, 0.0, 0.0)), None),
    ('spatial_40mm', {'a1': 60e3, 'a5': 30e3}, sm.Loads(tip_force=(0.0, 0.0, -0.29), gravity=G),
     'free'),
], ids=['planar', 'spatial'])
def test_tip_compliance_is_reciprocal_under_dead_loads(name, p, loads, plane):
    """Maxwell-Betti: under conservative loads the tip compliance is symmetric (nothing in
    the kernels imposes it); a stable state's is positive definite and not flagged.  A
    cable is not a dead load: no verdict.  (The planar arm without its weight: upright,
    under its weight, this load tips it over sideways.)"""
    arm = sm.load_arm(name)
    st = sm.solve(arm, p, loads, sensitivities=True, bend_plane=plane)
    c = st.tip_force_jacobian
    # Measured 8e-7 (planar) and 3.5e-6 (spatial) of the largest entry at 18 steps.
    assert np.abs(c - c.T).max() < 1e-4 * np.abs(c).max()
    assert st.sensitivities.unstable is False and st.sensitivities.tip_compliance_min > 0
    pulled = sm.solve(arm, p, dataclasses.replace(loads, cables=(
        sm.Cable(0.2, (-0.3, 0.0, 0.235)),)), sensitivities=True, bend_plane=plane)
    assert pulled.sensitivities.unstable is None


# The planar kernel's own variational equations against central differences of its
# solves: measured 2e-9 to 3.2e-7 (the finite differences' own error; bound 1e-5).  The
# out-of-plane force column comes from the 3-D kernel and is compared with 3-D differences
# (measured 1.5e-8 to 2.4e-6; bound 1e-4).
@pytest.mark.parametrize('name, p, loads', [
    ('planar_30mm', [20e3, 60e3], sm.Loads(cables=(sm.Cable(0.67, (-0.3, 0.0, 0.235)),))),
    ('planar_30mm', [5e3, 60e3], sm.Loads(tip_force_local=(0.2, 0.0, 0.0))),
    ('planar_two_segment', [50e3, 20e3, 20e3, 20e3], sm.Loads(gravity=G)),
], ids=['cable', 'follower', 'two_segments'])
def test_planar_paths_match_finite_differences(name, p, loads):
    arm = sm.load_arm(name)
    # The planar kernel's in-plane state (upright, the two-segment arm falls sideways).
    st = sm.solve(arm, p, loads, sensitivities=True, allow_unstable=True)
    assert st.bend_plane == 'planar'
    s, fd = st.sensitivities, _fd(arm, st, loads)
    xz = [0, 2]
    assert _rel(s.plates, fd.plates) < 1e-5
    assert _rel(s.plates_force[:, :, xz], fd.plates_force[:, :, xz]) < 1e-5
    assert _rel(s.tip_rotation, fd.tip_rotation) < 1e-5
    assert _rel(s.plates_force[:, :, 1], fd.plates_force[:, :, 1]) < 1e-4


def test_pressure_only_sensitivities_skip_the_force_columns():
    """``sensitivities='pressures'``: the same pressure columns, the force columns NaN and
    named unavailable (a load covariance then raises a typed error)."""
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0))
    full = sm.solve(arm, [5e3, 80e3], loads, sensitivities=True)
    lean = sm.solve(arm, [5e3, 80e3], loads, sensitivities='pressures')
    np.testing.assert_allclose(lean.plate_jacobian, full.plate_jacobian, rtol=1e-12,
                               atol=1e-20)
    assert np.isnan(lean.tip_force_jacobian).all()
    assert lean.sensitivities.unavailable == ('tip_force[0]', 'tip_force[1]', 'tip_force[2]')
    cov = sm.tip_covariance(lean, 1e6)
    np.testing.assert_allclose(cov.tip, sm.tip_covariance(full, 1e6).tip, rtol=1e-12)
    with pytest.raises(sm.InputError, match='no tip-force sensitivity.*sensitivities=True'):
        sm.tip_covariance(lean, 1e6, np.eye(3) * 1e-4)
    for bad in (np.array(['pressures']), np.array('pressures'), np.array([1, 2]), 'Pressures'):
        with pytest.raises(sm.InputError, match='sensitivities must be'):
            sm.solve(arm, [5e3, 80e3], loads, sensitivities=bad)


def test_unloaded_closed_form_states_are_linearized_and_flagged_one_sided():
    """Unloaded, every actuator sits at zero force: the law's kink between tension and
    compression.  The pressure columns are smooth (measured 1e-7 against finite
    differences; bound 1e-5); the load columns are one-sided and flagged."""
    arm = sm.load_arm('planar_30mm')
    st = sm.solve(arm, [5e3, 60e3], sm.Loads(), sensitivities=True)
    assert st.method == 'closed_form' and st.sensitivities.one_sided
    assert _rel(st.plate_jacobian, _fd(arm, st, sm.Loads()).plates) < 1e-5
    four = sm.load_arm('four_segment_40mm')
    p = np.full(8, 20e3)
    p[0] = 50e3
    st4 = sm.solve(four, p, sm.Loads(), sensitivities=True)
    assert _rel(st4.plate_jacobian, _fd(four, st4, sm.Loads()).plates) < 1e-5  # 1.2e-7


@pytest.mark.parametrize('p, loads', [
    ([60e3, 20e3, 20e3, 20e3, 30e3, 20e3], sm.Loads(gravity=G, tip_force=(0.0, 0.0, -0.29))),
    ([60e3, 5e3, 5e3, 5e3, 5e3, 5e3], sm.Loads(gravity=G)),
], ids=['two_planes', 'one_actuator'])
def test_fixed_bend_plane_variational_jacobians_match_its_finite_differences(p, loads):
    """The fixed plane's own variational equations (``_kernels.tangent_fixed``: the bend angle set
    at each segment base moves with the inputs) against central differences of fixed-plane
    solves: measured 1.5e-7 and 1.4e-6 relative (bound 1e-5).  Columns the fixed plane
    cannot carry (a tip twist that outgrows the solver's acceptance within one
    finite-difference step) are NaN and named, the same ones the differences find."""
    arm = sm.load_arm('spatial_40mm')
    st = sm.solve(arm, p, loads, bend_plane='fixed', sensitivities=True)
    s, fd = st.sensitivities, _fd(arm, st, loads)
    assert st.bend_plane == 'fixed' and s.method == 'variational'
    assert s.unavailable == fd.unavailable and s.unavailable
    ok = np.isfinite(fd.plates_force[0, 0])
    assert _rel(s.plates, fd.plates) < 1e-5
    assert _rel(s.tip_rotation, fd.tip_rotation) < 1e-5
    assert _rel(s.plates_force[:, :, ok], fd.plates_force[:, :, ok]) < 1e-5
    assert np.isnan(s.plates_force[:, :, ~ok]).all()


def test_a_straight_fixed_plane_state_gets_finite_differences():
    """Found by a hostile-input pass: at uniform pressures the arm is straight, the fixed
    plane has no bend angle of its own, and its linearization (which holds the plane)
    gave zero off-plane rows where a pressure change bends the arm out of that plane
    (+-7.7e-7 m/Pa).  Such states get central differences, which agree with one-sided
    ones (the response is smooth: measured 6.6e-4 relative to a 10 Pa forward difference,
    whose own error is first order; bound 1e-2)."""
    arm = sm.load_arm('spatial_40mm')
    loads = sm.Loads(gravity=G)
    st = sm.solve(arm, np.full(6, 50e3), loads, bend_plane='fixed', sensitivities=True)
    assert st.sensitivities.method == 'finite_difference'
    up = sm.solve(arm, np.full(6, 50e3) + [0, 10.0, 0, 0, 0, 0], loads, start=st,
                  bend_plane='fixed', tol=1e-12)
    forward = (up.tip_position - st.tip_position) / 10.0
    assert abs(st.tip_jacobian[1, 1]) > 1e-7
    assert _rel(st.tip_jacobian[:, 1], forward) < 1e-2


def test_fixed_and_free_planes_agree_where_they_coincide():
    """With one actuator pressurized under gravity, fixed and free describe the same
    shape (tips 3e-8 m apart): two kernels and two sets of variational equations give the
    same derivatives (measured 1.3e-6 and 3e-6 apart; bound 1e-5)."""
    arm = sm.load_arm('spatial_40mm')
    loads = sm.Loads(gravity=G)
    p = [60e3, 5e3, 5e3, 5e3, 5e3, 5e3]
    fixed = sm.solve(arm, p, loads, bend_plane='fixed', sensitivities=True)
    free = sm.solve(arm, p, loads, sensitivities=True)
    assert fixed.sensitivities.method == free.sensitivities.method == 'variational'
    assert _rel(fixed.tip_jacobian[:, 0], free.tip_jacobian[:, 0]) < 1e-5
    ok = np.isfinite(fixed.tip_force_jacobian[0])
    assert _rel(fixed.tip_force_jacobian[:, ok], free.tip_force_jacobian[:, ok]) < 1e-5


def test_no_sensitivities_unless_asked_and_typed_errors():
    arm = sm.load_arm('planar_30mm')
    st = sm.solve(arm, [0, 50e3])
    assert st.sensitivities is None
    with pytest.raises(AttributeError, match='sensitivities=True'):
        st.tip_jacobian
    with pytest.raises(sm.InputError, match='sensitivities=True'):
        sm.tip_covariance(st, 1e4)
    with pytest.raises(sm.InputError, match="sensitivities must be True, False or 'pressures'"):
        sm.solve(arm, [0, 50e3], sensitivities='yes')
    failed = sm.solve(arm, [0, 50e3], sm.Loads(tip_force=(0.0, 0.0, -50.0)),
                      sensitivities=True)
    assert not failed.converged
    with pytest.raises(AttributeError, match='the solve did not converge'):
        failed.tip_jacobian
    good = sm.solve(arm, [0, 50e3], sensitivities=True)
    for bad in (-1.0, [1.0], [np.nan, 1.0]):
        with pytest.raises(sm.InputError, match='pressure_variance'):
            sm.tip_covariance(good, bad)


# ------------------------------------------------------------------ covariance vs Monte Carlo

@pytest.mark.parametrize('name, p, loads', [
    ('planar_30mm', [20e3, 80e3], sm.Loads(tip_force=(-0.67, 0.0, 0.0))),
    ('spatial_40mm', [60e3, 20e3, 20e3, 20e3, 30e3, 20e3],
     sm.Loads(gravity=G, tip_force=(0.0, 0.0, -0.29))),
], ids=['planar', 'spatial'])
def test_tip_covariance_agrees_with_monte_carlo(name, p, loads):
    """1 kPa pressure noise per channel: the first-order covariance against 2,000 solves
    at random pressures.  Sampling error of a covariance from 2,000 samples is ~3 %; the
    issue allows 10 % (measured 6.6 % planar, 1.1 % spatial, Frobenius norm)."""
    arm = sm.load_arm(name)
    st = sm.solve(arm, p, loads, sensitivities=True)
    cov = sm.tip_covariance(st, 1e3 ** 2)
    assert cov.first_order and cov.tip.shape == (3, 3) and cov.tip_pose.shape == (6, 6)
    assert not cov.plates[0].any()                # the base plate does not move
    rng = np.random.default_rng(0)
    tips = np.array([sm.solve(arm, np.asarray(p) + rng.normal(0, 1e3, len(p)), loads,
                              start=st).tip_position for _ in range(2000)])
    mc = np.cov(tips.T)
    assert np.linalg.norm(mc - cov.tip) / np.linalg.norm(cov.tip) < 0.10


@pytest.mark.parametrize('name, p, loads, sigma_pa', [
    ('planar_30mm', [20e3, 80e3], sm.Loads(tip_force=(-0.67, 0.0, 0.0)), [0.3e3, 2e3]),
    ('spatial_40mm', [60e3, 20e3, 20e3, 20e3, 30e3, 20e3],
     sm.Loads(gravity=G, tip_force=(0.0, 0.0, -0.29)), [0.5e3, 1e3, 1.5e3, 2e3, 0.25e3, 3e3]),
], ids=['planar', 'spatial'])
def test_the_tip_pose_covariance_agrees_with_monte_carlo_per_channel(name, p, loads,
                                                                     sigma_pa):
    """The node publishes ``tip_pose``: position and rotation vector (base frame), 6 x 6.
    Oracle: 2,000 solves with a different noise per channel, the rotation vector of each
    tip plate against the nominal one by scipy (``R_i R_0^T`` as a rotation vector).
    Entries compared in units of the predicted standard deviations: sampling error of a
    correlation from 2,000 samples ~0.02 (measured max 0.025 planar, 0.073 spatial);
    bound 0.15.  Mutations it catches: variances applied in reverse channel order (0.56
    and 10.3 off), the rotation rows' sign flipped (1.9 off).  Directions the first-order
    covariance says do not move (a planar arm's y and its x, z rotations) must not move
    in the Monte Carlo either."""
    from scipy.spatial.transform import Rotation
    arm = sm.load_arm(name)
    st = sm.solve(arm, p, loads, sensitivities=True)
    sigma = np.asarray(sigma_pa)
    cov = sm.tip_covariance(st, sigma ** 2).tip_pose
    r0 = Rotation.from_quat(st.plate_poses[-1, 3:])
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(2000):
        s = sm.solve(arm, np.asarray(p) + rng.normal(0, sigma), loads, start=st)
        w = (Rotation.from_quat(s.plate_poses[-1, 3:]) * r0.inv()).as_rotvec()
        rows.append(np.concatenate([s.tip_position, w]))
    mc = np.cov(np.array(rows).T)
    d = np.sqrt(np.diag(cov))
    on = d > 1e-9 * d.max()
    err = (mc - cov)[np.ix_(on, on)] / np.outer(d[on], d[on])
    assert np.abs(err).max() < 0.15, err
    # Rounding of the quaternions: measured 3e-11 of the largest entry; bound 1e-9.
    assert np.abs(mc[~on]).max(initial=0.0) < 1e-9 * mc.max()


def test_first_order_probes_every_noise_direction():
    """planar_30mm at (10, 70) kPa under gravity and 0.02 N sideways, 1 kPa noise: along
    the dominant noise direction the tip stays within 18 % of linear at 2 sigma, along the
    minor one it departs 9.7 mm (94 % of the 10.3 mm spread).  The check probes both and
    declares first order void, and a 400-sample Monte Carlo agrees (its covariance is off
    the first-order one by more than the 10 % the covariance test allows; sampling error of
    400 samples ~7 %, measured 25 % on the largest eigenvalue)."""
    arm = sm.load_arm('planar_30mm')
    loads = sm.Loads(gravity=G, tip_force=(0.0, 0.02, 0.0))
    p0 = np.array([10e3, 70e3])
    st = sm.solve(arm, p0, loads, sensitivities=True)
    cov = sm.tip_covariance(st, 1e3 ** 2)
    assert cov.probed.shape == (2, 2)
    # The probes span the noise: 2 sigma each, orthogonal in sigma-scaled pressures.
    np.testing.assert_allclose(cov.probed @ cov.probed.T / 1e6, 4.0 * np.eye(2), atol=1e-9)
    assert not cov.first_order and 'noise direction 2 of 2' in cov.note
    assert 0.5 < cov.nonlinearity < 2.0
    rng = np.random.default_rng(3)
    tips = np.array([sm.solve(arm, p0 + rng.normal(0, 1e3, 2), loads, start=st).tip_position
                     for _ in range(400)])
    mc = np.cov(tips.T)
    assert np.linalg.norm(mc - cov.tip) / np.linalg.norm(cov.tip) > 0.10


def test_load_covariance_adds_the_compliance_term():
    """A measured tip force with covariance S_F adds J_F S_F J_F^T: with no pressure noise
    the tip covariance of an isotropic 0.01 N force noise is 1e-4 J_F J_F^T exactly."""
    arm = sm.load_arm('planar_30mm')
    st = sm.solve(arm, [20e3, 80e3], sm.Loads(tip_force=(-0.67, 0.0, 0.0)),
                  sensitivities=True)
    cov = sm.tip_covariance(st, 0.0, load_covariance=1e-4 * np.eye(3))
    jf = st.tip_force_jacobian
    np.testing.assert_allclose(cov.tip, 1e-4 * jf @ jf.T, rtol=1e-12, atol=1e-20)


def test_near_a_fold_first_order_is_declared_invalid():
    """The 20 mm arm pulled left by 0.67 N has a second branch (cold at 60 kPa) that ends
    at a fold near 52.5 kPa: there 2 sigma of noise leaves the branch, and the covariance
    says so; 7 kPa away the same branch is linear enough."""
    arm = sm.load_arm('planar_20mm')
    loads = sm.Loads(tip_force=(-0.67, 0.0, 0.0))
    st = sm.solve(arm, [5e3, 60e3], loads, allow_unstable=True)
    far = sm.solve(arm, [5e3, 60e3], loads, start=st, sensitivities=True, allow_unstable=True)
    assert sm.tip_covariance(far, 275.0 ** 2).first_order
    near = far
    for p in np.arange(59e3, 52.9e3, -1e3):
        near = sm.solve(arm, [5e3, p], loads, start=near, continuation=False,
                        sensitivities=True, allow_unstable=True)
        assert near.converged
    cov = sm.tip_covariance(near, 600.0 ** 2)
    assert not cov.first_order and 'near a fold' in cov.note


def test_tip_covariance_arguments_are_named_verbatim():
    """Every argument check of sm.tip_covariance names the argument, what it must be and
    the unit (mutation testing: changed messages and moved checks went unnoticed)."""
    arm = sm.load_arm('planar_30mm')
    st = sm.solve(arm, [0, 50e3], sensitivities=True)
    pressures_only = sm.solve(arm, [0, 50e3], sensitivities='pressures')
    var = 'pressure_variance must be one finite number >= 0 or 2 of them [Pa^2], got '
    lc = ('load_covariance must be a symmetric positive semi-definite finite 3 x 3 matrix '
          '[N^2], got ')
    for call, message in (
            (lambda: sm.tip_covariance(st, True), var + 'True'),
            (lambda: sm.tip_covariance(st, -1.0), var + '-1.0'),
            (lambda: sm.tip_covariance(st, [1.0, 2.0, 3.0]), var + '[1.0, 2.0, 3.0]'),
            (lambda: sm.tip_covariance(st, [1.0, float('nan')]), var + '[1.0, nan]'),
            (lambda: sm.tip_covariance(st, 'x'), var + "'x'"),
            (lambda: sm.tip_covariance(st, 1.0, [[1, 2, 0], [0, 1, 0], [0, 0, 1]], check=False),
             lc + '[[1, 2, 0], [0, 1, 0], [0, 0, 1]]'),
            (lambda: sm.tip_covariance(st, 1.0, [[-1, 0, 0], [0, 1, 0], [0, 0, 1]],
                                       check=False), lc + '[[-1, 0, 0], [0, 1, 0], [0, 0, 1]]'),
            (lambda: sm.tip_covariance(st, 1.0, [[1, 0], [0, 1]], check=False),
             lc + '[[1, 0], [0, 1]]'),
            (lambda: sm.tip_covariance(pressures_only, 1.0, np.eye(3), check=False),
             "no tip-force sensitivity (tip_force[0], tip_force[1], tip_force[2]): solve "
             "with sensitivities=True (these are 'pressures' only)"),
            (lambda: sm.tip_covariance(sm.solve(arm, [0, 50e3]), 1.0),
             'tip_covariance needs solve(..., sensitivities=True)'),
            (lambda: sm.tip_covariance(st, 1.0, check=1), 'check must be True or False, got 1')):
        with pytest.raises(sm.InputError) as err:
            call()
        assert str(err.value) == message
    # A PSD load covariance at the rounding floor is accepted (eigenvalue -1e-13 N^2).
    near = np.diag([1.0, 1.0, -1e-13])
    sm.tip_covariance(st, 1.0, near, check=False)
