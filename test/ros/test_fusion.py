# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The node's measurement fusion without ROS (``softarm_ros.fusion``): the truth is a
solve with the unknown load known; the IMU's sign is checked by its innovation at the
truth (a flipped gravity would be far outside the gate)."""
import dataclasses

import numpy as np
import pytest

import softarm_model as sm
from softarm_ros.fusion import Fusion, FusionConfig

G = (0.0, 0.0, -9.81)
ARM = sm.load_arm('spatial_40mm')
P = np.array([50e3, 0.0, 20e3, 0.0, 0.0, 0.0])
F = np.array([0.05, -0.03, -0.1])
LOADS = sm.Loads(gravity=G)
TRUTH = sm.solve(ARM, P, dataclasses.replace(LOADS, tip_force=tuple(F)), tol=1e-12)
OPEN = sm.solve(ARM, P, LOADS)


def test_the_configuration_comes_from_the_node_parameters():
    assert FusionConfig.from_values({'estimation': 'off'}, 7) is None
    c = FusionConfig.from_values({'estimation': 'tip_force, pressure_offset',
                                  'imu_plates': '3,5', 'measured_tip_sigma': 2e-4}, 7)
    assert c.unknown == ('tip_force', 'pressure_offset') and c.imu_plates == (3, 5)
    assert c.tip_sigma_m == 2e-4
    with pytest.raises(sm.ConfigError, match='imu_plates: plate 9 out of range'):
        FusionConfig.from_values({'estimation': 'tip_force', 'imu_plates': '9'}, 7)
    with pytest.raises(sm.ConfigError, match='imu_plates must be plate indices'):
        FusionConfig.from_values({'estimation': 'tip_force', 'imu_plates': 'tip'}, 7)
    with pytest.raises(sm.ConfigError, match="estimation: unknown 'wind' is not one of"):
        Fusion(ARM, FusionConfig(('wind',)), LOADS)


def test_tip_markers_are_fused_silence_falls_back_and_faults_are_counted():
    fu = Fusion(ARM, FusionConfig(('tip_force',), tip_sigma_m=3e-4, timeout_s=0.5), LOADS)
    got = fu.fuse(P, LOADS, 0, 0, OPEN)
    assert got.estimate is None and got.fallback == 'no measurement yet'
    assert got.state is OPEN
    rng = np.random.default_rng(4)
    for k in range(30):
        t = int(k * 1e8)
        assert fu.submit_tip(TRUTH.tip_position + rng.normal(0, 3e-4, 3), None, t, t) is None
        got = fu.fuse(P, LOADS, t, t, OPEN)
        assert got.fallback is None and got.estimate.converged
    d = got.estimate.values['tip_force'] - F
    assert float(d @ np.linalg.solve(got.estimate.covariance, d)) < 16.3   # chi2(3) 99.9 %
    # The fused tip is the truth's within what 30 markers of 0.3 mm allow (~0.1 mm);
    # the open-loop one (no tip force) is ~10 mm off.
    assert np.linalg.norm(got.state.tip_position - TRUTH.tip_position) < 1e-3
    assert np.linalg.norm(OPEN.tip_position - TRUTH.tip_position) > 5e-3
    assert fu.stats['fused'] == 30 and fu.stats['fallbacks'] == 1
    # Between markers the filter predicts (same shape, no new information).
    t = int(30 * 1e8)
    again = fu.fuse(P, LOADS, t, t, OPEN)
    assert again.estimate.status is sm.Status.PREDICTION_ONLY and fu.stats['predictions'] == 1
    # Silent past the timeout: open loop, with the reason.
    late = fu.fuse(P, LOADS, t + int(1e9), t + int(1e9), OPEN)
    assert late.estimate is None and 'silent for' in late.fallback and late.state is OPEN
    # Non-finite markers are faults, not used.
    assert 'not finite' in fu.submit_tip((np.nan, 0, 0), None, t, t)
    assert fu.stats['faults'] == 1
    s = fu.summary()
    assert s['estimation_fused'] == 30 and s['estimation_observability_rank'] == '3 of 3'
    assert len(s['estimate_tip_force'].split()) == 3


def test_an_imu_reads_the_support_force_in_its_plate_axes():
    fu = Fusion(ARM, FusionConfig(('tip_force',), imu_plates=(3,), imu_sigma=0.01), LOADS)
    rot = TRUTH.rotations[TRUTH.plate_index[3]]
    accel = -(rot.T @ np.array(G))            # at rest an accelerometer reads -g
    assert fu.submit_imu(3, accel, None, 0, 0) is None
    m = fu._imu[3][0]
    np.testing.assert_allclose(m.direction, rot.T @ np.array(G) / 9.81, atol=1e-12)
    # At the truth's load the prediction matches: the squared Mahalanobis distance of the
    # innovation is small (the sign flipped would put it at ~4 / 0.01^2).
    got = sm.estimate(ARM, P, [m], loads=LOADS, prior=sm.Prior(F, np.eye(3) * 1e-6),
                      gate=0.999)
    assert got.rejected == () and got.innovations[0] < 1e-3
    assert 'no direction' in fu.submit_imu(3, (0.0, 0.0, 0.0), None, 0, 0)


def test_a_delayed_marker_is_fused_with_the_pressures_at_its_stamp():
    """Pressures sweep; each marker is taken 0.2 s before it arrives.  Fused at its own
    stamp (the inputs then, from the history), the estimate finds the truth's force; a
    marker older than the last fused one is late and not used."""
    fu = Fusion(ARM, FusionConfig(('tip_force',), tip_sigma_m=3e-4, timeout_s=5.0), LOADS)
    loads_true = dataclasses.replace(LOADS, tip_force=tuple(F))
    ps = [P + np.array([20e3 * np.sin(0.05 * k), 0, 0, 0, 0, 0]) for k in range(60)]
    truths = {}
    start = None
    for k, p in enumerate(ps):
        truths[k] = start = sm.solve(ARM, p, loads_true, start=start)
    delay = 4                                  # samples of 0.05 s: 0.2 s
    for k in range(delay, 60):
        t = int(k * 5e7)
        marker = truths[k - delay].tip_position
        fu.submit_tip(marker, None, int((k - delay) * 5e7), t)
        got = fu.fuse(ps[k], LOADS, t, t, OPEN)
        assert got.fallback is None
    d = got.estimate.values['tip_force'] - F
    # Noise-free markers: the truth's force within a few of the reported sigma (the prior's
    # pull and the walk); fused with the current pressures instead (stamps ignored), the
    # sweep's ~4 kPa over the delay leaves it off by 0.066 N (measured; fused at their
    # stamps: 0.003 N).
    assert float(d @ np.linalg.solve(got.estimate.covariance, d)) < 16.3
    assert np.abs(d).max() < 0.02
    # A marker stamped before the last one fused is late.
    fu.submit_tip(truths[0].tip_position, None, 0, int(61 * 5e7))
    fu.fuse(ps[-1], LOADS, int(61 * 5e7), int(61 * 5e7), OPEN)
    assert fu.stats['late'] == 1


def test_a_measured_tip_pose_also_sees_the_tip_moment():
    """A tip pose (PoseStamped) carries the tip plate's rotation: with a tip force and a
    tip moment unknown, positions alone see 3 of the 6 directions (a moment and a force
    can put the tip in the same place), the pose all 6 (observability rank: geometry),
    and the estimate meets the truth solved with both loads known."""
    moment = np.array([0.004, -0.003, 0.002])                  # N m
    loads = dataclasses.replace(LOADS, tip_force=tuple(F), tip_moment=tuple(moment))
    truth = sm.solve(ARM, P, loads, tol=1e-12)
    unknown = ('tip_force', 'tip_moment')
    only = Fusion(ARM, FusionConfig(unknown, tip_sigma_m=2e-4, timeout_s=5.0), LOADS)
    assert only.submit_tip(truth.tip_position, None, 0, 0) is None
    got = only.fuse(P, LOADS, 0, 0, OPEN)
    assert got.estimate.observability.rank == 3
    fu = Fusion(ARM, FusionConfig(unknown, tip_sigma_m=2e-4, tip_rotation_sigma=1e-3,
                                  timeout_s=5.0), LOADS)
    pose = truth.plate_poses[-1]
    for k in range(20):
        t = int(k * 1e8)
        assert fu.submit_tip_pose(pose[:3], pose[3:], t, t) is None
        got = fu.fuse(P, LOADS, t, t, OPEN)
        assert got.fallback is None and got.estimate.converged
    est = got.estimate
    assert est.observability.rank == 6
    # Noise-free poses: the error is the prior's pull and the random walk's lag, inside
    # three posterior sigmas (measured: force 0.0035-0.005 N against sigmas 0.03-0.24 N,
    # moment 0.0004-0.001 N m against 0.015-0.04 N m).
    sd = np.sqrt(np.diag(est.covariance))
    np.testing.assert_array_less(np.abs(est.values['tip_force'] - F), 3 * sd[:3])
    np.testing.assert_array_less(np.abs(est.values['tip_moment'] - moment), 3 * sd[3:])
    assert np.linalg.norm(got.state.tip_position - truth.tip_position) < 1e-4
    assert 'not finite' in fu.submit_tip_pose((0, 0, np.nan), (0, 0, 0, 1), 0, 0)
    assert 'unit norm' in fu.submit_tip_pose((0, 0, 0.2), (0, 0, 0, 2.0), 0, 0)
    assert fu.stats['faults'] == 2
    assert FusionConfig.from_values({'estimation': 'tip_force',
                                     'measured_tip_rotation_sigma': 0.05},
                                    7).tip_rotation_sigma == 0.05
