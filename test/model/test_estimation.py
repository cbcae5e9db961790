# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Unknown loads and biases from partial measurements (``sm.estimate``, ``sm.LoadFilter``).

Every expected value comes from outside the estimator: the truth is a ``solve`` with the
unknown known; the covariance is the linear-Gaussian posterior built here from this
file's own central differences of ``solve``; the unobservable directions are the
geometric ones (no tip-force y on an arm confined to its plane; no turn about gravity
from a gravity direction); the covariance's calibration is a Monte Carlo over truths
drawn from the prior.
"""
import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import softarm_model as sm

G = (0.0, 0.0, -9.81)
SPATIAL = ('spatial_40mm', {'a1': 50e3, 'a3': 20e3})
PLANAR = ('table:planar_30mm', {'left': 20e3, 'right': 60e3})   # confined to its plane


def _arm(name):
    arm = sm.load_arm(name.split(':')[-1])
    return dataclasses.replace(arm, planar_only=True) if name.startswith('table:') else arm


def _settled(arm, p, known, tip, sd, n, sigma, seed):
    """A tip-force LoadFilter (prior ``sigma`` [N], walk 0.01 N/sqrt(s)) after ``n``
    markers at 10 Hz: ``tip`` [m] plus noise ``sd`` [m].  (filter, last estimate, rng)."""
    flt = sm.LoadFilter(arm, unknown=('tip_force',), loads=known, prior={'tip_force': sigma},
                        process_noise={'tip_force': 0.01})
    rng = np.random.default_rng(seed)
    for k in range(n):
        got = flt.update(0.1 * k, p, [sm.TipPosition(tip + rng.normal(0, sd, 3), sd ** 2)])
    return flt, got, rng


def _truth(arm, p, loads):
    st = sm.solve(arm, p, loads, tol=1e-12)
    assert st.converged and st.stable and not st.snapped
    return st


def _fd_tip(arm, p, loads, f, h=1e-5):
    """This file's own d(tip)/d(tip force) [m/N]: central differences of solve."""
    cols = []
    for j in range(3):
        hi, lo = np.array(f, float), np.array(f, float)
        hi[j] += h
        lo[j] -= h
        a = sm.solve(arm, p, dataclasses.replace(loads, tip_force=tuple(hi)), tol=1e-12)
        b = sm.solve(arm, p, dataclasses.replace(loads, tip_force=tuple(lo)), tol=1e-12)
        cols.append((a.tip_position - b.tip_position) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize('case', [SPATIAL, PLANAR], ids=['spatial', 'planar'])
def test_a_tip_force_is_recovered_from_a_tip_marker(case):
    name, p = case
    arm = _arm(name)
    # (The planar arm upright under its weight falls sideways: no gravity for it here.)
    known = sm.Loads(gravity=G) if name.startswith('spatial') else sm.Loads()
    f = (0.1, -0.05, -0.15) if name.startswith('spatial') else (-0.2, 0.0, 0.05)
    truth = _truth(arm, p, dataclasses.replace(known, tip_force=f))
    r = 1e-8                                                # (0.1 mm)^2
    got = sm.estimate(arm, p, [sm.TipPosition(truth.tip_position, r)], loads=known,
                      unknown=('tip_force',))
    assert got.converged and got.status is sm.Status.CONVERGED and got.message == 'converged'
    # Noise-free data: the MAP is the truth pulled towards the prior mean (0, sigma 1 N)
    # by  Sigma P^-1 f  (Sigma the posterior from this file's differences), to first
    # order.  The iteration stops where Gauss-Newton would gain less than COST_TOL: an
    # error of up to sqrt(2 COST_TOL) posterior sigmas (~1e-3 sigma).  Measured: 1.5e-6 N
    # on the spatial arm (sigma 3e-3 N).
    h = _fd_tip(arm, p, known, f)
    sigma = np.linalg.inv(h.T @ h / r + np.eye(3))
    tol = 3.0 * np.sqrt(2.0 * sm.estimation.COST_TOL) * np.sqrt(np.linalg.eigvalsh(sigma)[-1])
    np.testing.assert_allclose(got.values['tip_force'], f - sigma @ np.array(f), atol=tol)
    # The fused tip: the truth's, moved by the pull through the tip Jacobian (second
    # order in the pull: ~1e-12 m).
    np.testing.assert_allclose(got.state.tip_position - truth.tip_position,
                               h @ (got.values['tip_force'] - f),
                               atol=1e-3 * np.abs(h @ (got.values['tip_force'] - f)).max())
    assert got.state.stable
    # The arm confined to its plane cannot see a sideways force (its own test below).
    assert got.observability.rank == (2 if name.startswith('table:') else 3)
    assert got.residuals[0].chi2 < 1e-2         # the pull's share: |H Sigma f|^2 / r
    assert got.values['tip_force'].shape == (3,) and got.sigma['tip_force'].shape == (3,)


def test_the_covariance_is_the_linear_gaussian_posterior():
    name, p = SPATIAL
    arm = _arm(name)
    known = sm.Loads(gravity=G)
    f = np.array([0.05, 0.02, -0.1])
    truth = _truth(arm, p, dataclasses.replace(known, tip_force=tuple(f)))
    r = np.diag([1e-6, 4e-6, 2.5e-7])                       # (1, 2, 0.5 mm)^2
    prior_sd = np.array([0.3, 0.2, 0.5])
    got = sm.estimate(arm, p, [sm.TipPosition(truth.tip_position, r)], loads=known,
                      unknown='tip_force',
                      prior=sm.Prior(np.zeros(3), np.diag(prior_sd ** 2)))
    h = _fd_tip(arm, p, known, got.values['tip_force'])
    want = np.linalg.inv(h.T @ np.linalg.inv(r) @ h + np.diag(prior_sd ** -2))
    # The estimator's columns are exact (variational); these differences carry ~1e-7
    # relative error (10 Pa / 1e-5 N steps at 1e-12, test_sensitivity).  Measured: 2e-6.
    np.testing.assert_allclose(got.covariance, want, rtol=1e-4, atol=1e-4 * np.abs(want).max())
    np.testing.assert_allclose(got.tip_covariance, h @ want @ h.T, rtol=1e-4,
                               atol=1e-4 * np.abs(h @ want @ h.T).max())
    # The residual, whitened by hand
    res = got.residuals[0]
    np.testing.assert_allclose(res.normalized, res.residual / np.sqrt(np.diag(r)), rtol=1e-12)
    assert res.chi2 == pytest.approx(float(res.normalized @ res.normalized))


def test_an_arm_confined_to_its_plane_cannot_see_a_sideways_tip_force():
    arm = dataclasses.replace(sm.load_arm('planar_30mm'), planar_only=True)
    p = {'right': 60e3}
    truth = _truth(arm, p, sm.Loads(tip_force=(-0.2, 0.0, 0.05)))
    got = sm.estimate(arm, p, [sm.TipPosition(truth.tip_position, 1e-8)],
                      unknown=('tip_force',))
    obs = got.observability
    assert obs.rank == 2 and not obs.full and obs.condition == np.inf
    (direction,) = obs.unobservable
    assert set(direction) == {'tip_force.y'} and abs(direction['tip_force.y']) == 1.0
    # The unseen component keeps its prior (mean 0, sigma 1 N); the seen ones are found.
    assert got.values['tip_force'][1] == 0.0
    assert got.sigma['tip_force'][1] == pytest.approx(sm.estimation.DEFAULT_SIGMA['tip_force'])
    np.testing.assert_allclose(got.values['tip_force'][[0, 2]], (-0.2, 0.05), atol=1e-4)


def test_a_base_imu_finds_the_mounting_tilt_but_not_the_turn_about_gravity():
    name, p = SPATIAL
    arm = _arm(name)
    tilt = np.array([0.08, -0.05, 0.0])                     # rad, about base x and y
    g_true = Rotation.from_rotvec(tilt).apply(G)
    truth = _truth(arm, p, sm.Loads(gravity=tuple(g_true)))
    ghat = g_true / np.linalg.norm(g_true)
    # The base plate's axes are the base frame: an IMU there reads gravity's direction.
    imu = sm.PlateGravity(0, ghat, 1e-6)
    tip = sm.TipPosition(truth.tip_position, 1e-6)
    got = sm.estimate(arm, p, [imu, tip], loads=sm.Loads(gravity=G),
                      unknown=('gravity_direction',))
    assert got.converged and got.observability.rank == 2
    (direction,) = got.observability.unobservable
    # The turn no direction measurement can see: about gravity itself (-z at the estimate,
    # to first order in the tilt).
    v = np.array([direction.get(f'gravity_direction.{c}', 0.0) for c in 'xyz'])
    assert abs(abs(v @ ghat) - 1.0) < 0.01
    g_est = Rotation.from_rotvec(np.array(got.values['gravity_direction'])).apply(G)
    # A 1e-3 (rad-sized) IMU sigma over one sample: the direction is found to ~1e-3 rad;
    # noise-free it is found to the solve's tolerance.  Measured: 1e-9.
    np.testing.assert_allclose(g_est / 9.81, ghat, atol=1e-6)


def test_a_pressure_offset_is_recovered_from_a_tip_marker_and_a_plate_pose():
    name, p = PLANAR
    arm = _arm(name)
    offset = np.array([0.0, 3.0e3])                          # the right channel reads 3 kPa low
    p_true = {'left': p['left'] + offset[0], 'right': p['right'] + offset[1]}
    truth = _truth(arm, p_true, sm.Loads())
    ms = [sm.TipPosition(truth.tip_position, 1e-8),
          sm.PlatePose(3, truth.plate_poses[3], np.diag([1e-8] * 3 + [1e-6] * 3))]
    got = sm.estimate(arm, p, ms, unknown='pressure_offset',
                      prior={'pressure_offset': 1e5})
    assert got.converged
    # Noise-free: found to the solve's tolerance through d(tip)/dp (~1e-6 m/Pa): ~1e-4 Pa.
    np.testing.assert_allclose(got.values['pressure_offset'], offset, atol=0.05)


def test_a_force_scale_and_a_point_force_use_differences_and_are_recovered():
    name, p = SPATIAL
    arm = _arm(name)
    true_arm = dataclasses.replace(arm, law=dataclasses.replace(arm.law, force_scale=1.15))
    pf = (0.0, 0.05, -0.08)
    truth = _truth(true_arm, p, sm.Loads(gravity=G, point_forces=(sm.PointForce(3, pf),)))
    ms = [sm.TipPosition(truth.tip_position, 1e-8),
          sm.PlatePosition(3, truth.plate_positions[3], 1e-8),
          sm.PlatePose(5, truth.plate_poses[5], np.diag([1e-8] * 3 + [1e-6] * 3))]
    got = sm.estimate(arm, p, ms, loads=sm.Loads(gravity=G),
                      unknown=('force_scale', 'point_force:3'),
                      prior={'force_scale': 100.0, 'point_force:3': 100.0})
    assert got.converged and got.observability.full
    # Noise-free, a prior 100 wide: the pull is ~sigma_post^2 / 1e4 (negligible); the stop
    # (COST_TOL) leaves up to sqrt(2 COST_TOL) posterior sigmas.  The difference columns
    # (1e-5 / 1e-4 steps at 1e-11 N) do not move the answer, only the path to it.
    slack = 3.0 * np.sqrt(2.0 * sm.estimation.COST_TOL)
    assert abs(got.values['force_scale'][0] - 1.15) <= slack * got.sigma['force_scale'][0]
    np.testing.assert_array_less(np.abs(got.values['point_force:3'] - pf),
                                 slack * got.sigma['point_force:3'] + 1e-12)
    assert got.sigma['force_scale'][0] < 0.2           # it is seen, not the prior's 100


def test_the_covariance_is_calibrated_over_truths_drawn_from_the_prior():
    name, p = SPATIAL
    arm = _arm(name)
    known = sm.Loads(gravity=G)
    rng = np.random.default_rng(7)
    sd_f, sd_m = 0.08, 1e-3                                 # N; m (marker noise)
    nees = []
    for _ in range(40):
        f = rng.normal(0.0, sd_f, 3)
        truth = _truth(arm, p, dataclasses.replace(known, tip_force=tuple(f)))
        z = truth.tip_position + rng.normal(0.0, sd_m, 3)
        got = sm.estimate(arm, p, [sm.TipPosition(z, sd_m ** 2)], loads=known,
                          unknown='tip_force', prior={'tip_force': sd_f})
        assert got.converged
        d = got.values['tip_force'] - f
        nees.append(float(d @ np.linalg.solve(got.covariance, d)))
    # Linear-Gaussian: NEES ~ chi2(3), mean 3, so the mean of 40 has sigma sqrt(6 / 40)
    # = 0.39; 4 sigma either side.  Measured: 3.1.
    assert 3.0 - 1.55 < np.mean(nees) < 3.0 + 1.55


def test_the_load_filter_narrows_on_a_constant_load_and_refuses_time_going_back():
    name, p = SPATIAL
    arm = _arm(name)
    known = sm.Loads(gravity=G)
    f = np.array([0.04, -0.03, -0.1])
    truth = _truth(arm, p, dataclasses.replace(known, tip_force=tuple(f)))
    rng = np.random.default_rng(3)
    flt = sm.LoadFilter(arm, unknown=('tip_force',), loads=known,
                        prior={'tip_force': 0.1}, process_noise={'tip_force': 1e-4})
    sig = []
    for k in range(25):
        z = truth.tip_position + rng.normal(0.0, 5e-4, 3)
        got = flt.update(0.1 * k, p, [sm.TipPosition(z, 2.5e-7)])
        assert got.converged
        sig.append(got.sigma['tip_force'])
    sig = np.array(sig)
    # Information adds up: after n samples the posterior is (P^-1 + n H^T R^-1 H)^-1 (the
    # random walk adds (1e-4)^2 N^2/s, negligible over 2.4 s), with H this file's
    # differences at the truth; the filter's H is taken at its estimates, within a few
    # posterior sigmas (<= 0.1 N) of it, where the compliance differs by a few %
    # (measured: 2 %).
    h = _fd_tip(arm, p, known, f)
    for n in (1, 25):
        want = np.linalg.inv(np.eye(3) / 0.1 ** 2 + n * h.T @ h / 2.5e-7)
        np.testing.assert_allclose(sig[n - 1], np.sqrt(np.diag(want)), rtol=0.05)
    d = got.values['tip_force'] - f
    assert float(d @ np.linalg.solve(got.covariance, d)) < 16.3     # chi2(3) at 99.9 %
    with pytest.raises(sm.InputError, match='backwards'):
        flt.update(1.0, p, [sm.TipPosition(truth.tip_position, 2.5e-7)])
    flt.reset()
    again = flt.update(0.0, p, [sm.TipPosition(truth.tip_position, 2.5e-7)])
    np.testing.assert_allclose(again.sigma['tip_force'], sig[0], rtol=0.05)


def test_plate_rotation_sensitivities_match_differences_of_solve():
    name, p = SPATIAL
    arm = _arm(name)
    loads = sm.Loads(gravity=G, tip_force=(0.05, 0.0, -0.1))
    st = sm.solve(arm, p, loads, sensitivities=True, tol=1e-12)
    sens = st.sensitivities
    h = 1e-5
    for j in range(3):
        hi, lo = np.array(loads.tip_force), np.array(loads.tip_force)
        hi[j] += h
        lo[j] -= h
        a = sm.solve(arm, p, dataclasses.replace(loads, tip_force=tuple(hi)), tol=1e-12)
        b = sm.solve(arm, p, dataclasses.replace(loads, tip_force=tuple(lo)), tol=1e-12)
        for k in range(arm.n_plates):
            ra = Rotation.from_quat(a.plate_poses[k, 3:])
            rb = Rotation.from_quat(b.plate_poses[k, 3:])
            fd = (ra * rb.inv()).as_rotvec() / (2 * h)
            # Differences at 1e-5 N: ~1e-7 relative (test_sensitivity); 1e-5 of the
            # largest column entry.  Measured: 3e-8.
            np.testing.assert_allclose(sens.plate_rotation_force[k, :, j], fd,
                                       atol=1e-5 * np.abs(sens.plate_rotation_force).max())
    np.testing.assert_array_equal(sens.plate_rotation[-1], sens.tip_rotation)


@pytest.mark.parametrize('call, match', [
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             unknown=('wind',)), "unknown 'wind' is not one of"),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             unknown=('point_force:99',)), 'a plate index in'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.PlatePosition(12, (0, 0, 0.2), 1e-6)]),
     'PlatePosition.plate=12 out of range'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.PlateGravity(0, (0, 0, -1), 1e-4)]),
     'needs loads with gravity'),
    (lambda arm: sm.estimate(arm, [0] * 6, []), 'at least one'),
    (lambda arm: sm.estimate(arm, [0] * 6, [(0, 0, 0.2)]), 'must be a TipPosition'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             prior={'tip_moment': 1.0}), "prior names 'tip_moment'"),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             unknown=('gravity_direction',)), 'needs loads with non-zero'),
    (lambda arm: sm.TipPosition((0, 0, np.nan), 1e-6), 'finite'),
    (lambda arm: sm.TipPosition((0, 0, 0.2), [[1, 2, 0], [2, 1, 0], [0, 0, 1]]),
     'positive definite'),
    (lambda arm: sm.TipPosition((0, 0, 0.2), -1.0), 'positive definite'),
    (lambda arm: sm.PlatePose(1, (0, 0, 0, 0, 0, 0, 2.0), 1e-6), 'unit norm'),
    (lambda arm: sm.PlateGravity(1, (0, 0, 0), 1e-6), 'non-zero'),
    (lambda arm: sm.LoadFilter(arm, process_noise={'tip_moment': 1.0}),
     "process_noise names 'tip_moment'"),
])
def test_bad_estimation_inputs_are_typed_errors(call, match):
    arm = sm.load_arm('spatial_40mm')
    with pytest.raises(sm.InputError, match=match):
        call(arm)


def _whitened_fit(arm, p, loads, ms_fn, prior_sd):
    """This file's own MAP fit: scipy's least_squares over cold solves, differences."""
    from scipy.optimize import least_squares

    def residual(theta):
        st = sm.solve(arm, p, dataclasses.replace(loads, tip_force=tuple(theta)), tol=1e-12)
        assert st.converged
        return np.concatenate([ms_fn(st), theta / prior_sd])
    return least_squares(residual, np.zeros(3), method='trf', x_scale=prior_sd,
                         diff_step=1e-6, jac='3-point', ftol=1e-14, xtol=1e-14,
                         gtol=1e-14).x


@pytest.mark.parametrize('seed', range(20))
def test_a_brute_force_fit_reaches_the_same_estimate(seed):
    """scipy.optimize.least_squares over solve with finite differences (no sensitivities,
    no warm starts, no trust region of ours) on random static cases."""
    rng = np.random.default_rng(100 + seed)
    name = ('spatial_40mm', 'table:planar_30mm')[seed % 2]
    arm = _arm(name)
    loads = sm.Loads(gravity=G) if arm.planar is False else sm.Loads()
    p = rng.uniform(10e3, 70e3, len(arm.channels))
    f = rng.normal(0.0, 0.08, 3)
    if arm.planar_only:
        f[1] = 0.0
    truth = sm.solve(arm, p, dataclasses.replace(loads, tip_force=tuple(f)), tol=1e-12)
    assert truth.converged and truth.stable and not truth.snapped
    sd_m = 5e-4
    z = truth.tip_position + rng.normal(0.0, sd_m, 3)
    pose = truth.plate_poses[3].copy()
    pose[:3] += rng.normal(0.0, sd_m, 3)
    pose_cov = np.diag([sd_m ** 2] * 3 + [1e-4] * 3)
    meas = [sm.TipPosition(z, sd_m ** 2), sm.PlatePose(3, pose, pose_cov)]
    prior_sd = np.full(3, 0.2)
    got = sm.estimate(arm, p, meas, loads=loads, prior={'tip_force': 0.2}, tol=1e-11,
                      cost_tol=1e-10)
    assert got.converged, (got.status, got.iterations)

    def ms_fn(st):
        return np.concatenate([m.residual(st) / np.sqrt(np.diag(m.covariance))
                               for m in meas])     # diagonal covariances: whitened
    want = _whitened_fit(arm, p, loads, ms_fn, prior_sd)
    # Both stop near the same minimum: ours where Gauss-Newton gains < cost_tol (1e-10:
    # 1.4e-5 posterior sigmas, sigma <= 0.2 N: <= 3e-6 N), scipy's at 1e-14.  Measured:
    # 4e-5 relative at most over these 20 (the bar: 1e-4).
    np.testing.assert_allclose(got.values['tip_force'], want, rtol=0,
                               atol=1e-4 * np.abs(want).max())



def test_the_filter_gates_an_outlier_predicts_without_measurements_and_relaxes():
    name, p = SPATIAL
    arm = _arm(name)
    known = sm.Loads(gravity=G)
    f = np.array([0.04, -0.03, -0.1])
    truth = _truth(arm, p, dataclasses.replace(known, tip_force=tuple(f)))
    sd = 5e-4
    flt, got, rng = _settled(arm, p, known, truth.tip_position, sd, 10, 0.1, 5)
    assert got.rejected == ()
    before = got
    h = _fd_tip(arm, p, known, before.values['tip_force'])
    cov = before.covariance + np.eye(3) * 0.01 ** 2 * 0.1
    # The gate's statistic is twice the MAP cost of the fit with the instant's data: for a
    # linear model exactly the innovation's r^T (H P H^T + R)^-1 r, here built by hand
    # with this file's H and the filter's belief plus the walk over 0.1 s.  A good marker
    # (linear regime: 0.5 mm against a compliance that barely changes over the belief's
    # 0.02 N): within 5 %.
    probe = sm.LoadFilter(arm, unknown=('tip_force',), loads=known,
                          prior=sm.Prior(before.vector, cov), gate=0.999)
    z = truth.tip_position + rng.normal(0, sd, 3)
    good = probe.update(0.0, p, [sm.TipPosition(z, sd ** 2)])
    r = z - before.state.tip_position
    d2_lin = float(r @ np.linalg.solve(h @ cov @ h.T + np.eye(3) * sd ** 2, r))
    assert good.rejected == () and good.innovations[0] == pytest.approx(d2_lin, rel=0.05)
    # A marker 20 mm off: far beyond chi^2(3)'s 99.9 % (16.3): not fused.
    z = truth.tip_position + np.array([0.02, 0.0, 0.0])
    out = flt.update(1.0, p, [sm.TipPosition(z, sd ** 2)])
    assert out.rejected == (0,) and out.status is sm.Status.PREDICTION_ONLY
    assert out.innovations[0] > 100.0
    np.testing.assert_array_equal(out.values['tip_force'], before.values['tip_force'])
    np.testing.assert_allclose(out.covariance, cov, rtol=1e-12)
    # No measurement: the prediction alone (mean kept, the walk's variance added).
    idle = flt.update(3.0, p, [])
    assert idle.status is sm.Status.PREDICTION_ONLY and idle.observability.rank == 0
    np.testing.assert_allclose(idle.covariance, cov + np.eye(3) * 0.01 ** 2 * 2.0,
                               rtol=1e-12)
    # Time constants: first-order Gauss-Markov back to the prior (mean 0, 0.1 N).
    gm = sm.LoadFilter(arm, unknown=('tip_force',), loads=known, prior={'tip_force': 0.1},
                       time_constants={'tip_force': 2.0})
    one = gm.update(0.0, p, [sm.TipPosition(truth.tip_position, sd ** 2)])
    pred = gm.predict(2.0)                                  # one time constant later
    a = np.exp(-1.0)
    np.testing.assert_allclose(pred.mean, a * one.vector, rtol=1e-12)
    np.testing.assert_allclose(pred.covariance, a * a * one.covariance
                               + (1 - a * a) * np.eye(3) * 0.01, rtol=1e-12)


def test_the_filter_restarts_from_the_prior_when_the_gate_refuses_a_load_change():
    name, p = SPATIAL
    arm = _arm(name)
    known = sm.Loads(gravity=G)
    f1, f2 = np.array([0.0, 0.0, -0.05]), np.array([0.15, 0.1, -0.1])
    t1 = _truth(arm, p, dataclasses.replace(known, tip_force=tuple(f1)))
    t2 = _truth(arm, p, dataclasses.replace(known, tip_force=tuple(f2)))
    sd = 3e-4
    flt, got, rng = _settled(arm, p, known, t1.tip_position, sd, 20, 0.3, 9)
    assert flt.restarts == 0 and got.rejected == ()
    # The load changes by 0.2 N, ~30 posterior sigmas: the gate refuses the new tips, and
    # on the third refused instant the belief restarts from the prior and fuses it.
    outs = [flt.update(2.0 + 0.1 * k, p, [sm.TipPosition(t2.tip_position
                                                         + rng.normal(0, sd, 3), sd ** 2)])
            for k in range(3)]
    assert [o.rejected for o in outs[:2]] == [(0,), (0,)]
    assert flt.restarts == 1 and 'restarted from the prior' in outs[2].note
    d = outs[2].values['tip_force'] - f2
    assert float(d @ np.linalg.solve(outs[2].covariance, d)) < 16.3  # chi2(3), 99.9 %


@pytest.mark.parametrize('call, match', [
    (lambda arm: sm.TipPosition((True, False, True), 1e-6), 'not bools or strings'),
    (lambda arm: sm.TipPosition(('1', '2', '3'), 1e-6), 'not bools or strings'),
    (lambda arm: sm.TipPosition((0, 0, 0.2), True), 'not bools or strings'),
    (lambda arm: sm.TipPosition((0, 0, 0.2), [[1e-8, 1e-8 * (1 - 1e-15), 0],
                                              [1e-8 * (1 - 1e-15), 1e-8, 0], [0, 0, 1e-8]]),
     'correlations are singular'),
    (lambda arm: sm.TipPosition((0, 0, 0.2), 1e-320), 'variances 1e-320'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             prior={'tip_force': 1e300}), 'sigma must be finite'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             prior={'tip_force': 1e-300}), 'eigenvalues'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             steps='abc'), 'steps must be an integer'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             steps=True), 'steps must be an integer'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             tol='x'), 'tol must be a number'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             max_iter=2.7), 'max_iter must be an integer'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             cost_tol=1e300), 'cost_tol must be finite and in'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             loads=sm.Loads(gravity=(0, 0, 0)),
                             unknown=('gravity_direction',)), 'non-zero gravity'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             unknown=('point_force:-1', 'point_force:6')), 'each plate once'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             unknown=('tip_force', 'point_force:-1')), 'the same load twice'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             unknown=('point_force:0',)), 'clamped base'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((0, 0, 0.2), 1e-6)],
                             unknown=('point_force: 3',)), 'a plate index'),
    (lambda arm: sm.estimate(arm, [0] * 6, [sm.TipPosition((1e300, 0, 0), 1e-8)]),
     'beyond any equilibrium'),
    (lambda arm: sm.LoadFilter('x'), 'arm must be an Arm'),
    (lambda arm: sm.LoadFilter(arm, process_noise='x'), 'process_noise must be a mapping'),
    (lambda arm: sm.LoadFilter(arm, steps='abc'), 'steps must be an integer'),
    (lambda arm: sm.LoadFilter(arm, restart_after=2.5), 'restart_after must be an integer'),
])
def test_more_bad_estimation_inputs_are_typed_errors(call, match):
    arm = sm.load_arm('spatial_40mm')
    with pytest.raises(sm.InputError, match=match):
        call(arm)


def test_a_four_decimal_quaternion_is_taken_and_normalized():
    m = sm.PlatePose(2, (0, 0, 0.1, 0.7071, 0, 0, 0.7071), 1e-6)
    assert np.linalg.norm(m.pose[3:]) == pytest.approx(1.0, abs=1e-15)
    g = sm.PlateGravity(1, (1e300, 1e300, 0.0), 1e-4)
    np.testing.assert_allclose(g.direction, (2 ** -0.5, 2 ** -0.5, 0.0), rtol=1e-12)


def test_prediction_stays_positive_definite_with_mixed_time_constants_and_walks():
    # A prior correlating a Gauss-Markov unknown (tau 0.5 s) with a random walk: the
    # noise back to the prior, s P0 s, keeps the covariance positive semi-definite.
    arm = sm.load_arm('spatial_40mm')
    c = np.diag([0.3 ** 2] * 3 + [0.02 ** 2] * 3)
    for i in range(3):
        c[i, 3 + i] = c[3 + i, i] = 0.9 * 0.3 * 0.02
    flt = sm.LoadFilter(arm, unknown=('tip_force', 'tip_moment'), loads=sm.Loads(gravity=G),
                        prior=sm.Prior(np.zeros(6), c), time_constants={'tip_force': 0.5},
                        process_noise={'tip_moment': 1e-4})
    p = {'a1': 50e3, 'a3': 20e3}
    st = _truth(arm, p, sm.Loads(gravity=G, tip_force=(0.05, 0.0, -0.1)))
    pose = sm.PlatePose(-1, st.plate_poses[-1], np.diag([1e-8] * 3 + [1e-6] * 3))
    flt.update(0.0, p, [sm.TipPosition(st.tip_position, 1e-8), pose])
    pred = flt.predict(10.0)
    assert np.linalg.eigvalsh(pred.covariance)[0] > 0.0
    # 20 time constants later the Gauss-Markov block is the prior's again
    np.testing.assert_allclose(pred.covariance[:3, :3], c[:3, :3], rtol=1e-6, atol=1e-12)
    with pytest.raises(sm.InputError, match='backwards'):
        flt.predict(-1.0)
    assert flt.update(10.0, p, [sm.TipPosition(st.tip_position, 1e-8), pose]).converged


def test_empty_updates_do_not_hold_off_the_restart_after_a_load_change():
    name, p = SPATIAL
    arm = _arm(name)
    known = sm.Loads(gravity=G)
    t1 = _truth(arm, p, sm.Loads(gravity=G, tip_force=(0.0, 0.0, -0.05)))
    t2 = _truth(arm, p, sm.Loads(gravity=G, tip_force=(0.15, 0.1, -0.1)))
    flt = sm.LoadFilter(arm, unknown=('tip_force',), loads=known, prior={'tip_force': 0.3},
                        process_noise={'tip_force': 0.01})
    for k in range(10):
        flt.update(0.1 * k, p, [sm.TipPosition(t1.tip_position, 9e-8)])
    t = 1.0
    for k in range(4):                     # a marker, then an update with none, ...
        flt.update(t, p, [sm.TipPosition(t2.tip_position, 9e-8)])
        flt.update(t + 0.05, p, [])
        t += 0.1
    assert flt.restarts == 1


def test_a_pose_with_an_anisotropic_rotation_covariance_reaches_the_brute_force_map():
    """The rotation residual's Jacobian carries J_r^-1(r): with a 0.1 rad tracker bias and
    rotation variances 1e-6 .. 1e-2 rad^2, the estimate is the MAP of scipy's
    least_squares over solve (without the factor it stopped 0.6 posterior sigma off)."""
    from scipy.spatial.transform import Rotation
    arm = sm.load_arm('spatial_40mm')
    p = np.array([50e3, 0, 20e3, 0, 0, 0])
    f = (0.05, 0.0, -0.1)
    truth = _truth(arm, p, sm.Loads(gravity=G, tip_force=f))
    pose = truth.plate_poses[5].copy()
    pose[3:] = (Rotation.from_rotvec((0.06, -0.05, 0.06)) * Rotation.from_quat(
        pose[3:])).as_quat()
    cov = np.diag([1e-8] * 3 + [1e-6, 1e-2, 1e-4])
    meas = [sm.PlatePose(5, pose, cov), sm.TipPosition(truth.tip_position, 1e-8)]
    got = sm.estimate(arm, p, meas, loads=sm.Loads(gravity=G), prior={'tip_force': 0.2},
                      tol=1e-11, cost_tol=1e-10)
    assert got.converged

    def ms_fn(st):
        return np.concatenate([m.residual(st) / np.sqrt(np.diag(m.covariance))
                               for m in meas])
    want = _whitened_fit(arm, p, sm.Loads(gravity=G), ms_fn, np.full(3, 0.2))
    # both at the same minimum: cost_tol 1e-10 leaves ~1e-5 posterior sigmas
    np.testing.assert_allclose(got.values['tip_force'], want,
                               atol=1e-3 * got.sigma['tip_force'].max())


def test_a_filter_over_forces_and_pressure_offsets_keeps_running():
    """Unknowns of very different units (N beside Pa: variances 1e-5 and 1e8) are not an
    ill-conditioned covariance; a filter over both runs on (it once refused its own
    belief after the first update)."""
    arm = sm.load_arm('spatial_40mm')
    p = {'a1': 50e3, 'a3': 20e3}
    st = _truth(arm, p, sm.Loads(gravity=G, tip_force=(0.05, 0.0, -0.1)))
    flt = sm.LoadFilter(arm, unknown=('tip_force', 'pressure_offset'),
                        loads=sm.Loads(gravity=G))
    for k in range(5):
        got = flt.update(0.1 * k, p, [sm.TipPosition(st.tip_position, 2.5e-7)])
        assert got.converged, got.status
