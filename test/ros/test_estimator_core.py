# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator logic without a ROS graph: queueing, reuse, stale loads, statistics."""

import numpy as np
import pytest
import yaml

import softarm_model as sm
from conftest import ROOT
from softarm_ros.estimator_core import EstimatorCore, Settings
from softarm_ros.parameters import SPECS, check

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


def test_a_cycle_is_its_own_readings_whatever_order_the_topics_arrive_in():
    """DDS keeps order per topic, not across topics: left k, left k+1, right k, right k+1
    once made the samples (left k+1, right k) and then stayed a cycle out of step.
    Readings sharing a stamp are one sensor cycle: the samples are the cycles sent, each
    with its own readings' stamps, and a partial cycle older than a whole one is dropped."""
    core = EstimatorCore(ARM, sm.Loads())
    sent = {k: (1e3 * k, 10e3 + 1e3 * k) for k in range(6)}
    got = []

    def take():
        while core.has_pending():
            got.append(core.latest_input()[0])
            core.solve_next()
    order = [(0, 0), (1, 0), (0, 1), (0, 2), (1, 1), (0, 3), (1, 2), (1, 3),
             (0, 4), (1, 5), (0, 5)]            # cycle 4's right reading is lost
    for ch, k in order:
        core.submit_channel(ch, sent[k][ch], k * 10_000_000, k * 10_000_000 + ch)
        take()
    assert [int(s.stamp_ns) // 10_000_000 for s in got] == [0, 1, 2, 3, 5]
    for s in got:
        k = s.stamp_ns // 10_000_000
        np.testing.assert_array_equal(s.pressures, sent[k])
        assert s.input_stamps == (s.stamp_ns, s.stamp_ns)


def test_stamps_that_stop_being_shared_fall_back_to_arrival():
    """A whole cycle first (shared stamps), then channel 1's stamps drift by 1 ns: after
    CYCLES_KEPT stamps with no whole cycle, samples are made by arrival again (never a
    silent stall)."""
    from softarm_ros.estimator_core import CYCLES_KEPT
    core = EstimatorCore(ARM, sm.Loads())
    core.submit_channel(0, 1e3, 10, 10)
    core.submit_channel(1, 2e3, 10, 10)
    core.solve_next()
    solved = 0
    for k in range(1, 3 * CYCLES_KEPT):
        t = 10 + 1000 * k
        core.submit_channel(0, 1e3, t, t)
        core.submit_channel(1, 2e3 + k, t + 1, t + 1)
        solved += core.solve_next() is not None
    # Two partial stamps per cycle: the fallback comes after CYCLES_KEPT / 2 + 1 cycles,
    # and every cycle after it is a sample.
    assert solved >= 3 * CYCLES_KEPT - 1 - (CYCLES_KEPT // 2 + 1)
    assert 'no longer shared' in core.stats.last_problem


def test_sensors_with_stamps_of_their_own_make_cycles_by_arrival():
    core = EstimatorCore(ARM, sm.Loads())
    core.submit_channel(0, 1e3, 5, 5)
    core.submit_channel(1, 2e3, 7, 7)                 # another stamp: no whole cycle
    s = core.latest_input()[0]
    assert list(s.pressures) == [1e3, 2e3] and s.stamp_ns == 5 and s.input_stamps == (5, 7)
    core.submit_channel(0, 1e3, 4, 8)                 # stamped before channel 0's newest
    core.submit_channel(1, 1e3, 7, 9)                 # equal: not backward
    assert core.stats.backward_stamps == 1
    assert core.summary(9)[2]['backward_stamps'] == 1


@pytest.mark.parametrize('dead', [0, 1])
def test_a_dead_channel_is_a_sensor_fault_not_its_last_value(dead):
    """Per channel: a channel silent beyond channel_timeout holds every sample back, is
    named at ERROR, and the level stays visible for fault_hold after it recovers."""
    core = EstimatorCore(ARM, sm.Loads(), Settings(channel_timeout_s=0.1, fault_hold_s=2.0))
    live, name = 1 - dead, ARM.channels[dead]
    core.submit_channel(0, 0.0, 0, 0)
    core.submit_channel(1, 20e3, 0, 0)
    assert core.solve_next().state is not None
    assert core.summary(int(0.05 * S))[0] == 0
    for k in range(1, 4):                                       # the live one at 25 Hz
        assert core.submit_channel(live, 30e3, k, int(0.04 * k * S)) is None or k == 3
    why = core.submit_channel(live, 40e3, 4, int(0.16 * S))     # the other silent 0.16 s
    assert why and repr(name) in why and not core.has_pending()
    level, msg, values = core.summary(int(0.25 * S))
    assert level == 2 and name in msg and 'silent' in msg and values['channel_faults'] >= 1
    core.submit_channel(dead, 10e3, 3, int(0.3 * S))            # it recovers
    core.submit_channel(live, 40e3, 3, int(0.3 * S))
    assert core.solve_next().state is not None
    level, msg, _v = core.summary(int(1.0 * S))
    assert level == 2 and 'ago' in msg                          # held, visibly
    core.submit_channel(dead, 10e3, 4, int(2.4 * S))
    core.submit_channel(live, 40e3, 4, int(2.4 * S))
    assert core.summary(int(2.5 * S))[0] == 0                   # then OK again


@pytest.mark.parametrize('bad', [0, 1])
def test_a_non_finite_channel_never_becomes_its_last_value(bad):
    core = EstimatorCore(ARM, sm.Loads())
    core.submit_channel(0, 0.0, 0, 0)
    core.submit_channel(1, 20e3, 0, 0)
    core.solve_next()
    why = core.submit_channel(bad, float('nan'), 1, 1)
    assert why and repr(ARM.channels[bad]) in why
    core.submit_channel(1 - bad, 25e3, 1, 1)
    assert not core.has_pending()                 # no sample with the stale value
    level, msg, _v = core.summary(2)
    assert level == 2 and ARM.channels[bad] in msg and 'non-finite' in msg
    core.submit_channel(bad, 5e3, 2, 2)
    core.submit_channel(1 - bad, 25e3, 2, 2)
    assert core.solve_next().sample.pressures[bad] == 5e3


def test_no_input_goes_stale_and_rates_are_reported_per_channel():
    core = EstimatorCore(ARM, sm.Loads(), Settings(stale_timeout_s=1.0))
    for k in range(11):                                   # 100 Hz for 0.1 s
        t = int(k * 0.01 * S)
        core.submit_channel(0, 0.0, t, t)
        core.submit_channel(1, 10e3, t, t)
    core.summary(int(0.1 * S))
    for k in range(11, 21):
        t = int(k * 0.01 * S)
        core.submit_channel(0, 0.0, t, t)
    _l, _m, values = core.summary(int(0.2 * S))
    assert values['input_rate_hz_left'] == '100.0'       # 10 messages in 0.1 s
    assert values['input_rate_hz_right'] == '0.0'
    level, msg, _v = core.summary(int(1.5 * S))
    assert level == 3 and 'no input' in msg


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


def test_reset_drops_the_followed_branch_and_the_reused_result():
    """After reset() the next sample is solved cold (as a first one), even where it
    equals the last within the resolution (no reuse of the forgotten state)."""
    core = EstimatorCore(ARM, sm.Loads(gravity=(0.0, 0.0, -9.81)),
                         Settings(pressure_resolution_pa=200.0))
    starts = []
    for k, p in enumerate((40e3, 40.5e3, 40.5e3)):
        core.submit_pressures(np.array([0.0, p]), k * 10 ** 7, k * 10 ** 7)
        out = core.solve_next()
        starts.append('reused' if out.reused else out.state.start)
    assert starts == ['cold', 'warm', 'reused']
    core.reset()
    core.submit_pressures(np.array([0.0, 40.5e3]), 4 * 10 ** 7, 4 * 10 ** 7)
    out = core.solve_next()
    assert not out.reused and out.state.start == 'cold'
    assert core.summary()[2]['resets'] == 1


def _calibrated_arm(tmp_path):
    """(file, arm): planar_30mm with a calibration of its right channel (gain, offset and
    lags), written as softarm-calibrate writes one."""
    data = yaml.safe_load(open(sm.bundled_arm_path('planar_30mm')))
    data['calibration'] = {'channels': {'right': {'offset_pa': -800.0, 'gain': 1.04,
                                                  'lag_rise_s': 0.2, 'lag_fall_s': 0.5}}}
    path = tmp_path / 'calibrated.yaml'
    path.write_text(yaml.safe_dump(data))
    return path, sm.load_arm(path)


def test_the_applied_conversion_and_calibration_are_named(tmp_path):
    """InputStage.describe: what the node logs at configure and reports in /diagnostics."""
    from softarm_ros.inputs import InputConfig, InputStage
    path, arm = _calibrated_arm(tmp_path)
    config = InputConfig.from_values({'pressure_scale': 1000.0, 'pressure_offset': 250.0})
    d = InputStage(EstimatorCore(arm, sm.Loads()), config).describe(str(path))
    assert d['pressure_conversion'] == 'gauge [Pa] = 1000 x reading - 250 Pa (gauge input)'
    assert d['calibration'] == ('model pressure = left: identity; right: max(0, 1.04 x '
                                f'lag(p; rise 0.2 s, fall 0.5 s) -800 Pa) (from {path})')
    plain = InputStage(EstimatorCore(ARM, sm.Loads()), InputConfig.from_values(
        {'pressure_reference': 'absolute'})).describe()
    assert plain == {'pressure_conversion': 'gauge [Pa] = 1 x reading - 101325 Pa '
                                            '(absolute input)', 'calibration': 'none'}


def test_inverse_commands_read_back_as_the_model_pressures(tmp_path):
    """softarm_inverse's per-channel readings, fed to the estimator's own input path (kPa,
    absolute sensors, a calibration with lags held long enough to settle), give back the
    model pressures the inverse found."""
    from types import SimpleNamespace

    from softarm_ros.inputs import InputConfig, InputStage
    from softarm_ros.inverse_node import command_readings
    path, arm = _calibrated_arm(tmp_path)
    config = InputConfig.from_values({'pressure_scale': 1000.0,
                                      'pressure_reference': 'absolute'})
    want = np.array([12e3, 61e3])
    readings = command_readings(want, config, arm.calibration, arm.channels)
    stage = InputStage(EstimatorCore(arm, sm.Loads()), config)
    for t in range(100):                     # 10 s at 10 Hz: the lags settle
        for k, value in enumerate(readings):
            stamp = SimpleNamespace(sec=t // 10, nanosec=(t % 10) * 10 ** 8)
            msg = SimpleNamespace(fluid_pressure=float(value), variance=0.0,
                                  header=SimpleNamespace(stamp=stamp))
            stage.channel(k, msg, t * 10 ** 8)
    sample, _received = stage.core.latest_input()
    # the lag's residue after 10 s is exp(-10 / 0.2) of the step: below 1e-6 Pa
    np.testing.assert_allclose(sample.pressures, want, rtol=0, atol=1e-6)
