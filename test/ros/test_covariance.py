# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The tip pose covariance the node publishes (softarm_ros.covariance): first order in
the pressure noise and the tip force, plus the model-error floor from the parameters or
the arm file's calibration residual."""
import numpy as np
import pytest
import yaml

import softarm_model as sm
from softarm_model.calibration import Calibration
from softarm_ros.covariance import (
    DEFAULT_POSITION_SIGMA_M,
    DEFAULT_ROTATION_SIGMA_RAD,
    model_error,
    tip_pose_covariance,
)

ARM = sm.load_arm('planar_30mm')


def test_the_floor_comes_from_the_parameters_else_the_calibration_else_the_default(tmp_path):
    assert model_error(ARM) == model_error(ARM, -1.0, -1.0)
    f = model_error(ARM)
    assert (f.position_sigma_m, f.rotation_sigma_rad) == (DEFAULT_POSITION_SIGMA_M,
                                                          DEFAULT_ROTATION_SIGMA_RAD)
    data = yaml.safe_load(open(sm.bundled_arm_path('planar_30mm')))
    data['calibration'] = {'channels': {}, 'model_error': {'position_sigma_m': 0.0012}}
    path = tmp_path / 'cal.yaml'
    path.write_text(yaml.safe_dump(data))
    cal_arm = sm.load_arm(path)
    f = model_error(cal_arm)
    assert f.position_sigma_m == 0.0012 and 'calibration' in f.source
    assert model_error(cal_arm, 0.002, 0.1).position_sigma_m == 0.002
    assert model_error(cal_arm, 0.0, 0.0).covariance.sum() == 0.0     # 0: no floor
    assert model_error(ARM, guess=False).covariance.sum() == 0.0      # the replay's
    assert model_error(cal_arm, guess=False).position_sigma_m == 0.0012
    np.testing.assert_array_equal(model_error(ARM, 0.001, 0.02).covariance,
                                  np.diag([1e-6] * 3 + [4e-4] * 3))


def test_the_calibration_residual_round_trips_and_bad_values_are_named(tmp_path):
    cal = Calibration((), 0.003)
    back = Calibration.from_mapping(cal.to_mapping(), ARM.channels)
    assert back == cal and cal.to_mapping()['model_error'] == {'position_sigma_m': 0.003}
    assert 'model_error' not in Calibration().to_mapping()
    key = 'calibration.model_error.position_sigma_m'
    for bad, key in (({'model_error': {'position_sigma_m': -1.0}}, key),
                     ({'model_error': {'position_sigma_m': 'x'}}, key),
                     ({'model_error': {'rotation': 1.0}}, 'calibration.model_error'),
                     ({'model_errors': {}}, 'calibration')):
        with pytest.raises(sm.ConfigError) as err:
            Calibration.from_mapping(bad, ARM.channels, source='arm.yaml')
        assert err.value.key == key and 'arm.yaml' in str(err.value)


def test_pressure_and_force_noise_add_to_the_floor():
    """Independent of sm.tip_covariance: J_p diag(var) J_p^T + s^2 J_F J_F^T + floor, with
    the Jacobians by central differences (100 Pa, 1 mN; solves to 1e-12 N)."""
    from scipy.spatial.transform import Rotation
    arm = sm.load_arm('spatial_40mm')
    p0 = np.array([40e3, 5e3, 20e3, 5e3, 5e3, 5e3])     # all > 0: differences both ways
    f0 = np.array([0.0, 0.0, -0.2])
    st = sm.solve(arm, p0, sm.Loads(tip_force=f0), sensitivities=True, tol=1e-12)
    r0 = Rotation.from_quat(st.plate_poses[-1, 3:])

    def pose(p, f):
        s = sm.solve(arm, p, sm.Loads(tip_force=f), start=st, tol=1e-12)
        return np.concatenate([s.tip_position, (Rotation.from_quat(s.plate_poses[-1, 3:])
                                                * r0.inv()).as_rotvec()])
    jp = np.array([(pose(p0 + 100 * e, f0) - pose(p0 - 100 * e, f0)) / 200
                   for e in np.eye(6)]).T
    jf = np.array([(pose(p0, f0 + 1e-3 * e) - pose(p0, f0 - 1e-3 * e)) / 2e-3
                   for e in np.eye(3)]).T
    var = np.full(6, 300.0 ** 2)
    floor = model_error(arm, 1e-3, 0.02)
    want = jp @ np.diag(var) @ jp.T + 0.05 ** 2 * jf @ jf.T + floor.covariance
    got = tip_pose_covariance(st, var, floor, force_sigma_n=0.05)
    # central differences: O(h^2), measured below 1e-5 of the largest entry; bound 1e-3
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-3 * np.abs(want).max())
    assert np.linalg.matrix_rank(got) == 6
    no_force = tip_pose_covariance(st, var, floor)
    assert np.all(np.diag(got - no_force) >= -1e-18) and np.trace(got - no_force) > 0


def test_the_floor_fit_recovers_a_known_model_error():
    """Tip errors drawn from N(0, C_i + M + s^2 I) with known pressure-noise C_i (random,
    rank 2 as a planar arm's) and motion capture M: the fitted floor is s to the sampling
    error of a 95 % quantile over 20,000 draws (about 1 %; bound 5 %), 0 where C_i + M
    explain the errors, and minimal (5 % smaller covers less than 95 %)."""
    from softarm_ros.covariance import fit_position_floor
    rng = np.random.default_rng(3)
    n, s_true = 20000, 0.8e-3
    a = rng.normal(size=(n, 3, 2)) * 0.4e-3
    a[:, 1] = 0.0                                            # nothing out of the plane
    c = a @ a.transpose(0, 2, 1)
    m = 2 * 0.3e-3 ** 2 * np.eye(3)
    total = c + m + s_true ** 2 * np.eye(3)
    e = np.einsum('nij,nj->ni', np.linalg.cholesky(total), rng.normal(size=(n, 3)))
    s = fit_position_floor(e, c, m)
    assert abs(s - s_true) < 0.05 * s_true, s
    e0 = np.einsum('nij,nj->ni', np.linalg.cholesky(c + m), rng.normal(size=(n, 3)))
    assert fit_position_floor(e0, c, m) == 0.0
    d2 = np.einsum('ni,ni->n', e, np.linalg.solve(c + m + (0.95 * s) ** 2 * np.eye(3),
                                                   e[:, :, None])[:, :, 0])
    assert np.mean(d2 <= 7.814727903251178) < 0.95
    assert fit_position_floor(np.full((2, 3), np.nan), c[:2], m) == 0.0     # nothing usable


def test_the_floor_fit_takes_a_planar_arm_without_measurement_noise():
    """A planar arm's covariance is singular (nothing out of its plane) and with
    --mocap-sigma-mm 0 so is C + M: e^T (C + M)^+ e over the support, and an error with a
    part outside it is outside every ellipsoid (no LinAlgError)."""
    from softarm_ros.covariance import fit_position_floor
    c = np.zeros((4, 3, 3))
    c[:, 0, 0] = c[:, 2, 2] = 1e-6
    e = np.array([[1e-4, 0, 0], [0, 0, 1e-4], [1e-4, 0, 1e-4], [0, 1e-4, 0]])
    assert fit_position_floor(e, c, np.zeros((3, 3)), coverage=0.75) == 0.0
    s = fit_position_floor(e, c, np.zeros((3, 3)), coverage=1.0)   # needs the y error in
    assert 1e-5 < s < 1e-3


def test_a_covariance_the_sensitivities_cannot_give_is_none():
    """The fixed bend plane has no tip-force columns: with wrench_force_sigma the node's
    covariance is None (the estimate is still published, without tip_pose)."""
    arm = sm.load_arm('spatial_40mm')
    st = sm.solve(arm, [40e3, 0, 0, 0, 0, 0], bend_plane='fixed', sensitivities=True)
    assert tip_pose_covariance(st, 300.0 ** 2, model_error(arm), force_sigma_n=0.05) is None
