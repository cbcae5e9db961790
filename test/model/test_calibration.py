# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Calibration from logs (issue 13): synthetic logs with known offsets, gains and lag are
calibrated back; a log with nothing to calibrate is left alone; the calibrated arm file
loads, validates and is applied by the replay (and the node: test_one_input_path)."""
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

import softarm_model as sm
from conftest import ROOT
from softarm_model.calibration import Calibration, ChannelCalibration, LagFilter, fit, lag_filter
from softarm_ros.inputs import InputConfig
from softarm_ros.replay import read_log, replay, summarize
from softarm_ros.replay.metrics import to_base_frame
from softarm_ros.synthetic import Perturbations, Protocol, generate

ARM = sm.load_arm('planar_30mm')
SCENE = sm.Loads(cables=(sm.Cable(0.67, (-0.3, 0.0, 0.235)),))
PROTOCOL = Protocol(('right',), (90e3,), trials=3)
# The bundled noise levels (pressure 0.275 kPa, 0.2 kPa quantization, mocap 0.3 mm), no
# actuator jitter (a model mismatch a channel calibration would absorb), seed fixed.
NOISE = dict(actuator_jitter_m=0.0, channel_gain_sigma=0.0, seed=4)


def _data(tmp_path, name, **pert):
    generate(ARM, SCENE, PROTOCOL, tmp_path / name,
             perturbations=Perturbations(**(NOISE | pert)))
    log = read_log(tmp_path / name, ARM, inputs=InputConfig(scene=SCENE))
    t = (np.array(log.series_t_ns) - log.start_ns) / 1e9
    return (t, np.array(log.series_pa), np.array(log.sample_series),
            [s.loads for s in log.samples],
            np.array([to_base_frame(s.plates_world) for s in log.samples]))


@pytest.fixture(scope='module')
def floor(tmp_path_factory):
    """Held-out errors of a log whose only errors are the sensor noises: the floor."""
    d = _data(tmp_path_factory.mktemp('floor'), 'noise', lag_inflate_s=0, lag_deflate_s=0)
    res = fit(ARM, *d, what=('offsets', 'gains'))
    return d, res


def test_offsets_and_gains_are_recovered(tmp_path, floor):
    """+1.5 kPa sensor offset and a 1.05 true/recorded gain on 'right': the model offset
    is -gain x 1.5 kPa (measured: 5.3 Pa off, gain 0.044 % off; bounds 50 Pa and 0.45 %,
    the seeds fixed), and the held-out error falls from 2.4 mm to the noise floor (0.8
    mm)."""
    d = _data(tmp_path, 'og', lag_inflate_s=0, lag_deflate_s=0,
              channel_offsets_pa=(0.0, 1500.0), channel_gains=(1.0, 1.05))
    res = fit(ARM, *d, what=('offsets', 'gains'))
    c = res.calibration.channel('right')
    assert abs(c.offset_pa - (-1.05 * 1500.0)) < 50.0
    assert abs(c.gain - 1.05) < 0.0045 * 1.05
    assert res.identified == {'left': False, 'right': True}
    assert res.calibration.channel('left') == ChannelCalibration()      # left at the prior
    base = floor[1].before['tip_error_m']
    assert res.before['tip_error_m'] > 2.5 * base
    assert res.after['tip_error_m'] < 1.1 * base
    assert res.std['right']['offset_pa'] < 300.0 and res.std['right']['gain'] < 0.01


def test_lag_time_constants_are_recovered(tmp_path, floor):
    """The bundled lag (0.25 s rising, 0.6 s falling) plus offset and gain: time constants
    within 20 % and 15 % (measured 4.9 % and 1.5 %), offset within 400 Pa and gain 1.5 %
    (measured 40 Pa, 0.16 %), held-out tip error from 14.8 mm to the floor."""
    d = _data(tmp_path, 'lag', channel_offsets_pa=(0.0, 1500.0), channel_gains=(1.0, 1.05))
    res = fit(ARM, *d, what=('offsets', 'gains', 'lag'))
    c = res.calibration.channel('right')
    assert abs(c.lag_rise_s - 0.25) < 0.2 * 0.25 and abs(c.lag_fall_s - 0.6) < 0.15 * 0.6
    assert abs(c.offset_pa - (-1.05 * 1500.0)) < 400.0 and abs(c.gain - 1.05) < 0.015 * 1.05
    base = floor[1].before['tip_error_m']
    assert res.before['tip_error_m'] > 10 * base and res.after['tip_error_m'] < 1.1 * base
    assert 'by trial: 2 of 3' in res.split


def test_the_law_force_scale_is_recovered(tmp_path, floor):
    """The true actuators 10 % stronger than the arm file's law (with the bundled lag):
    fitting lag and law recovers force_scale within 5e-4 (measured 1.09995) and the
    held-out tip error falls from 27.6 mm to the floor."""
    import dataclasses
    true = dataclasses.replace(ARM, law=dataclasses.replace(ARM.law, force_scale=1.1))
    generate(true, SCENE, PROTOCOL, tmp_path / 'law', perturbations=Perturbations(**NOISE))
    log = read_log(tmp_path / 'law', ARM, inputs=InputConfig(scene=SCENE))
    t = (np.array(log.series_t_ns) - log.start_ns) / 1e9
    res = fit(ARM, t, np.array(log.series_pa), np.array(log.sample_series),
              [s.loads for s in log.samples],
              np.array([to_base_frame(s.plates_world) for s in log.samples]),
              what=('lag', 'law'))
    assert abs(res.force_scale - 1.1) < 5e-4 and res.force_scale_std < 0.01
    base = floor[1].before['tip_error_m']
    assert res.before['tip_error_m'] > 10 * base and res.after['tip_error_m'] < 1.1 * base


def test_a_log_with_nothing_to_calibrate_is_left_alone(floor):
    """Noise only: offset within 0.3 kPa of 0, gain within 1 % of 1 (measured -61 Pa,
    1.0012) and the held-out error unchanged to 1 %."""
    _d, res = floor
    c = res.calibration.channel('right')
    assert abs(c.offset_pa) < 300.0 and abs(c.gain - 1.0) < 0.01
    assert res.after['tip_error_m'] == pytest.approx(res.before['tip_error_m'], rel=0.01)


def test_a_fit_against_the_wrong_loads_is_flagged_not_written_as_found(floor):
    """The user forgot the loads (the log's cable): no calibration can match, the fit runs
    into its bounds, and it says so instead of reporting a calibration."""
    (t, p, idx, loads, meas), _res = floor
    res = fit(ARM, t, p, idx, [sm.Loads()] * len(loads), meas, what=('offsets', 'gains'))
    assert any('ended at its bound' in w for w in res.warnings), res.warnings
    assert not res.identified['right']
    assert res.calibration.channel('right') == ChannelCalibration()


def test_the_streaming_filter_matches_the_series_filter():
    """The node's per-message LagFilter and the fit's series filter: the same numbers."""
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.005, 0.02, 400))
    x = np.clip(np.cumsum(rng.normal(0, 2e3, 400)), 0, None)
    cal = Calibration((('right', ChannelCalibration(offset_pa=-300.0, gain=1.1,
                                                    lag_rise_s=0.2, lag_fall_s=0.5)),))
    f = LagFilter(cal, ['left', 'right'])
    live = np.array([f(1, tk, xk) for tk, xk in zip(t, x)])
    want = np.maximum(1.1 * lag_filter(t, x, 0.2, 0.5) - 300.0, 0.0)
    np.testing.assert_allclose(live, want, rtol=1e-12, atol=1e-9)
    # First-order lag of a step: 1 - exp(-t / tau) (rising), independently.
    step = lag_filter(np.array([0.0, 0.1, 0.3]), np.array([0.0, 1.0, 1.0]), 0.2, 1.0)
    np.testing.assert_allclose(step, [0.0, 1 - np.exp(-0.5), 1 - np.exp(-1.5)])


def test_an_identity_calibration_returns_every_reading_whatever_its_stamp():
    """Equal and backward stamps were once dropped (the previous value kept): an identity
    calibration must be exact on any stamp sequence, with or without a lag elsewhere."""
    cal = Calibration((('left', ChannelCalibration(lag_rise_s=0.3, lag_fall_s=0.1)),))
    f = LagFilter(cal, ['left', 'right'])
    got = [f(1, 10.0, 50e3), f(1, 10.0, 80e3), f(1, 9.9, 90e3), f(1, 10.5, 20e3)]
    assert got == [50e3, 80e3, 90e3, 20e3]
    assert f.backward == [0, 1]
    # With a lag, a reading not newer than the clock is a step of zero duration: no change.
    assert f(0, 1.0, 10e3) == 10e3
    assert f(0, 1.0, 90e3) == 10e3 and f(0, 0.5, 0.0) == 10e3
    assert f(0, 1.3, 90e3) == pytest.approx(10e3 + (1 - np.exp(-1.0)) * 80e3, rel=1e-14)
    assert f.backward == [1, 1]


_stamps = st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(0.0, 1e5)), min_size=1,
                   max_size=40)


@settings(max_examples=150, deadline=None)
@given(_stamps, st.sampled_from([(0.0, 0.0), (0.2, 0.0), (0.0, 0.5), (0.2, 0.5)]),
       st.floats(0.5, 2.0), st.floats(-30e3, 30e3))
def test_the_message_filter_equals_the_series_filter_on_any_stamp_sequence(
        steps, lags, gain, offset):
    """Property: stamps moving forward, standing still or going back, the node's
    per-message filter and the fit's series filter give the same model pressures."""
    t = np.cumsum([dt for dt, _p in steps])
    x = np.array([p for _dt, p in steps])
    cal = Calibration((('right', ChannelCalibration(offset_pa=offset, gain=gain,
                                                    lag_rise_s=lags[0],
                                                    lag_fall_s=lags[1])),))
    f = LagFilter(cal, ['left', 'right'])
    live = np.array([f(1, tk, xk) for tk, xk in zip(t, x)])
    series = cal.apply(t, np.column_stack([x, x]), ['left', 'right'])[:, 1]
    np.testing.assert_allclose(live, series, rtol=1e-12, atol=1e-9)
    assert f.backward[1] == int(np.sum(t < np.maximum.accumulate(t)))


def test_the_calibration_block_is_validated_on_load(tmp_path):
    data = yaml.safe_load(open(sm.bundled_arm_path('planar_30mm')))
    for block, match in (({'channels': {'middle': {'gain': 1.0}}}, "unknown channel"),
                         ({'channels': {'right': {'gain': 3.0}}}, r'gain=3.0.*\[0.5, 2\]'),
                         ({'channels': {'right': {'lag': 1.0}}}, 'allowed keys'),
                         ({'chanels': {}}, r'keys channels and \(optional\) model_error')):
        path = tmp_path / 'arm.yaml'
        path.write_text(yaml.safe_dump(data | {'calibration': block}))
        with pytest.raises(sm.ConfigError, match=f'arm.yaml.*calibration.*{match}'):
            sm.load_arm(path)


def test_softarm_calibrate_writes_a_calibrated_arm_that_the_replay_uses(tmp_path):
    """End to end: a synthetic log with offset, gain and lag; softarm-calibrate writes the
    report and the arm file; the replay with that arm file meets the log with a third of
    the uncalibrated error or less (all samples; measured 14.8 -> 0.7 mm held out)."""
    generate(ARM, SCENE, PROTOCOL, tmp_path / 'log', perturbations=Perturbations(
        **(NOISE | dict(channel_offsets_pa=(0.0, 1500.0), channel_gains=(1.0, 1.05)))))
    scene = tmp_path / 'scene.yaml'
    scene.write_text('cables: [{tension: 0.67, anchor: [-0.3, 0.0, 0.235]}]\n')
    out = tmp_path / 'cal'
    res = subprocess.run([sys.executable, '-m', 'softarm_ros.calibrate', str(tmp_path / 'log'),
                          '--arm', 'planar_30mm', '--scene', str(scene), '--fit',
                          'offsets,gains,lag,law', '--out', str(out)], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    report = json.loads((out / 'calibration.json').read_text())
    assert report['channels']['left']['identified'] is False
    assert report['after']['tip_error_m'] < report['before']['tip_error_m'] / 5
    assert (out / 'calibration.png').stat().st_size > 1000
    calibrated = sm.load_arm(out / 'calibrated_arm.yaml')
    # The written arm file is the fit: read back, every value equals the report's (both
    # are written from one fit), and the fit is the log's truth: offset -1.05 x 1.5 kPa
    # and gain 1.05 (this fit, with lag and law: measured 29 Pa and 0.2 % off; bounds
    # 300 Pa and 2 %: an arm file 1 kPa off fails).
    c = calibrated.calibration.channel('right')
    for key in ('offset_pa', 'gain', 'lag_rise_s', 'lag_fall_s'):
        assert getattr(c, key) == report['channels']['right'][key], key
    assert abs(c.offset_pa - (-1.05 * 1500.0)) < 300.0 and abs(c.gain / 1.05 - 1) < 0.02
    assert calibrated.calibration.channel('left') == ChannelCalibration()
    assert calibrated.calibration.channel('right').lag_fall_s > 0.4
    # The log's law is the arm file's: the fitted force scale stays near 1 (the gain and
    # the scale trade off a little: 2 %).
    assert abs(calibrated.law.force_scale - 1.0) < 0.02
    assert report['law']['force_scale'] == calibrated.law.force_scale
    err = {}
    for name, arm in (('raw', ARM), ('calibrated', calibrated)):
        log = read_log(tmp_path / 'log', arm, inputs=InputConfig(scene=SCENE))
        err[name] = summarize(replay(log, arm, covariance=False), log)['tip_error_mm']
    assert err['calibrated'] < err['raw'] / 3, err
    bad = subprocess.run([sys.executable, '-m', 'softarm_ros.calibrate', str(tmp_path / 'log'),
                          '--arm', 'planar_30mm', '--fit', 'gains,shear', '--out', str(out)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and 'offsets, gains, lag, law' in bad.stderr


def test_the_bundled_planar_log_calibrates_and_the_replay_uses_the_result(tmp_path):
    """Issue 13's 'done': softarm-calibrate on a bundled log writes the report and the
    calibrated arm; softarm-replay with that arm meets the whole log better (measured:
    held-out tip 11.9 -> 0.8 mm; all samples 11.6 -> 0.83 mm)."""
    out = tmp_path / 'cal'
    res = subprocess.run([sys.executable, '-m', 'softarm_ros.calibrate',
                          str(ROOT / 'bags' / 'planar_30mm_cable'), '--arm', 'planar_30mm',
                          '--scene', str(ROOT / 'bags' / 'planar_30mm_cable.scene.yaml'),
                          '--fit', 'offsets,gains,lag', '--out', str(out), '--no-plots'],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    report = json.loads((out / 'calibration.json').read_text())
    assert report['synthetic'] and report['after']['tip_error_m'] < 2e-3
    rep = subprocess.run([sys.executable, '-m', 'softarm_ros.replay.cli',
                          str(ROOT / 'bags' / 'planar_30mm_cable'), '--arm',
                          str(out / 'calibrated_arm.yaml'), '--scene',
                          str(ROOT / 'bags' / 'planar_30mm_cable.scene.yaml'), '--out',
                          str(tmp_path / 'rep'), '--quiet', '--no-plots', '--no-mcap',
                          '--no-branch-check'], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert rep.returncode == 0, rep.stderr
    s = json.loads((tmp_path / 'rep' / 'summary.json').read_text())
    assert s['tip_error_mm'] < 2.5                    # 11.6 mm with the bundled arm
    # The model-error floor (fitted: 95 % of the held-out tips inside their ellipsoids) is
    # in the arm file and the report; with it the whole log's coverage is near 95 %
    # (measured 94.0 %; 93.2 % without the floor, 6 % uncalibrated).
    floor = sm.load_arm(out / 'calibrated_arm.yaml').calibration.model_position_sigma_m
    assert floor == report['model_position_sigma_m'] and 0.0 <= floor < 1e-3
    assert 0.92 <= s['inside_95_fraction'] <= 0.98, s['inside_95_fraction']


def test_before_and_after_cover_the_same_held_out_samples():
    """Where the prior's or the fit's solve fails on some held-out samples, both averages
    are taken over the samples both solved, and each says how many: four samples, the
    prior failing on sample 1 and the fit on sample 3, leave samples 0 and 2 (expected
    means computed here by hand from the plate distances)."""
    from softarm_model.calibration import _before_after
    measured = np.zeros((4, 3, 3))
    before = np.zeros((4, 3, 3))
    after = np.zeros((4, 3, 3))
    before[:, 1:, 0] = [[1e-3, 2e-3], [5e-3, 9e-3], [3e-3, 4e-3], [1e-3, 1e-3]]
    after[:, 1:, 0] = [[0.5e-3, 1e-3], [1e-3, 1e-3], [1e-3, 2e-3], [7e-3, 8e-3]]
    before[1] = np.nan
    after[3] = np.nan
    b, a, (tb, ta) = _before_after(before, after, measured)
    assert b['samples'] == a['samples'] == 2 and b['held_out'] == a['held_out'] == 4
    assert (b['unsolved'], a['unsolved']) == (1, 1)
    assert b['tip_error_m'] == pytest.approx((2e-3 + 4e-3) / 2, rel=1e-12)
    assert a['tip_error_m'] == pytest.approx((1e-3 + 2e-3) / 2, rel=1e-12)
    assert b['mean_error_m'] == pytest.approx((1e-3 + 2e-3 + 3e-3 + 4e-3) / 4, rel=1e-12)
    assert np.isnan(tb[1]) and np.isnan(ta[3]) and tb[3] == pytest.approx(1e-3)
