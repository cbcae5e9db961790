# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator logic without a ROS graph: queueing, reuse, stale loads, statistics."""

import numpy as np
import yaml

import softarm_model as sm
from softarm_ros.estimator_core import EstimatorCore, Settings
from softarm_ros.parameters import SPECS, check

from conftest import ROOT

ARM = sm.load_arm('planar_30mm')
S = 1_000_000_000


def test_newest_input_wins_and_drops_are_counted():
    core = EstimatorCore(ARM, sm.Loads())
    for k in range(5):
        assert core.submit_pressures([0.0, 10e3 * k], k, k) is None
    out = core.solve_next()
    assert out.sample.stamp_ns == 4 and core.stats.dropped == 4
    assert core.solve_next() is None


def test_unchanged_inputs_within_resolution_reuse_the_result():
    core = EstimatorCore(ARM, sm.Loads(), Settings(pressure_resolution_pa=200.0))
    core.submit_pressures([0.0, 50e3], 1, 1)
    a = core.solve_next()
    core.submit_pressures([0.0, 50e3 + 150.0], 2, 2)
    b = core.solve_next()
    assert b.reused and b.state is a.state and b.sample.stamp_ns == 2
    core.submit_pressures([0.0, 51e3], 3, 3)
    assert not core.solve_next().reused


def test_bad_inputs_are_rejected_with_reasons():
    core = EstimatorCore(ARM, sm.Loads())
    assert 'non-finite' in core.submit_pressures([np.nan, 0.0], 0, 0)
    assert 'expected 2' in core.submit_pressures([0.0], 0, 0)
    assert 'negative' in core.submit_pressures([-2000.0, 0.0], 0, 0)
    assert 'above p_max' in core.submit_pressures([0.0, 102e3], 0, 0)
    assert core.submit_pressures([-500.0, 100.5e3], 0, 0) is None   # within tolerance
    out = core.solve_next()
    assert out.state is not None and out.sample.pressures[0] == 0.0
    assert core.stats.bad_inputs == 4 and core.stats.out_of_domain == 1
    assert 'non-finite' in core.submit_wrench([np.inf, 0, 0], [0, 0, 0], False, 0)


def test_failed_solve_publishes_nothing_and_is_counted():
    core = EstimatorCore(ARM, sm.Loads())
    core.submit_wrench([-40.0, 0, 0], [0, 0, 0], False, 0)
    core.submit_pressures([0.0, 90e3], 1, 1)
    out = core.solve_next()
    assert out.state is None and 'no equilibrium' in out.problem
    level, msg, values = core.summary()
    assert level == 2 and values['convergence_failures'] == 1


def test_stale_wrench_falls_back_to_configured_loads_and_warns_once():
    core = EstimatorCore(ARM, sm.Loads(), Settings(load_timeout_s=0.5))
    core.submit_wrench([-0.5, 0, 0], [0, 0, 0], False, 0)
    core.submit_pressures([0.0, 50e3], 1, int(0.1 * S))
    assert core.solve_next().sample.loads.tip_force == (-0.5, 0.0, 0.0)
    core.submit_pressures([0.0, 60e3], 2, int(1.0 * S))
    assert core.solve_next().sample.loads == sm.Loads()
    assert core.take_stale_warning() and not core.take_stale_warning()
    assert core.summary()[0] == 1


def test_follower_wrench_goes_to_the_tip_frame():
    core = EstimatorCore(ARM, sm.Loads(gravity=(0, 0, -9.81)))
    core.submit_wrench([-0.3, 0, 0], [0, 0.01, 0], True, 0)
    core.submit_pressures([0.0, 50e3], 1, 1)
    loads = core.solve_next().sample.loads
    assert loads.tip_force_local == (-0.3, 0.0, 0.0) and loads.tip_moment_local[1] == 0.01
    assert loads.gravity == (0.0, 0.0, -9.81)


def test_parameter_file_uses_the_declared_names():
    data = yaml.safe_load((ROOT / 'config' / 'softarm_estimator.yaml').read_text())
    keys = set(data['/**']['ros__parameters'])      # any node name, any namespace
    assert keys == {s.name for s in SPECS}
    for s in SPECS:
        assert check(s.name, s.default) is None, s.name
    assert 'allowed' in check('input_mode', 'both')
    assert 'outside' in check('max_rate_hz', -1.0)


def test_per_channel_inputs_make_one_sample_per_sensor_cycle():
    core = EstimatorCore(ARM, sm.Loads())
    for k in range(3):
        t = k * 10_000_000
        assert core.submit_channel(0, 0.0, t, t) is None
        assert not core.has_pending()                     # waiting for channel 'right'
        core.submit_channel(1, 10e3 * (k + 1), t, t)
        assert core.solve_next().sample.pressures[1] == 10e3 * (k + 1)
    assert core.stats.dropped == 0


def test_a_silent_channel_stops_holding_samples_back():
    core = EstimatorCore(ARM, sm.Loads(), Settings(channel_timeout_s=0.1))
    core.submit_channel(0, 0.0, 0, 0)
    core.submit_channel(1, 20e3, 0, 0)
    core.solve_next()
    core.submit_channel(1, 30e3, 1, int(0.05 * S))
    assert not core.has_pending()
    core.submit_channel(1, 40e3, 2, int(0.2 * S))        # channel 'left' silent for 0.2 s
    assert core.solve_next().sample.pressures.tolist() == [0.0, 40e3]


def test_changing_the_scene_applies_to_the_next_sample():
    core = EstimatorCore(ARM, sm.Loads())
    core.submit_wrench([-0.2, 0, 0], [0, 0, 0], False, 0)
    core.scene = sm.Loads(friction=sm.Friction(0.3, (-1, 0, 0)))
    core.submit_pressures([0.0, 50e3], 1, 1)
    loads = core.solve_next().sample.loads
    assert loads.friction is not None and loads.tip_force == (-0.2, 0.0, 0.0)


def test_snaps_and_multiple_equilibria_are_counted_in_the_diagnostics():
    """The 20 mm arm under 0.9 N: a pressure ramp has two equilibria, then snaps at a fold."""
    arm = sm.load_arm('planar_20mm')
    core = EstimatorCore(arm, sm.Loads(tip_force=(-0.9, 0.0, 0.0)),
                         Settings(check_branch=True))
    states = []
    for k, p in enumerate(np.arange(0.0, 101e3, 5e3)):
        core.submit_pressures([0.0, p], k, k)
        states.append(core.solve_next().state)
    assert all(s is not None for s in states)
    n_multiple = sum(s.branch == 'multiple' for s in states)
    n_snaps = sum(s.snapped for s in states)
    assert n_multiple >= 3 and n_snaps >= 1
    _level, _msg, values = core.summary()
    assert values['multiple_equilibria'] == n_multiple and values['branch_snaps'] == n_snaps
