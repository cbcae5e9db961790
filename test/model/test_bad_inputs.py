# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The hostile-user findings of issue 10, each as a test: a typed error naming the value,
or the right answer; never a traceback, a hang or converged=True on a wrong answer."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import softarm_model as sm
from conftest import ROOT

ARM = sm.load_arm('planar_30mm')
BASE = {'name': 't', 'channels': ['left', 'right'],
        'segments': [{'length': 0.2, 'plates': 3, 'pair': {'width': 0.03}}]}


def _arm(**top):
    seg = dict(BASE['segments'][0], **top.pop('seg', {}))
    return {**BASE, **top, 'segments': [seg]}


@pytest.mark.parametrize('tol', [1, 1e10, True, 0.0, -1e-9, float('nan'), '1e-8'])
def test_tolerances_that_would_stop_early_are_refused(tol):
    with pytest.raises(sm.InputError, match='tol'):
        sm.solve(ARM, {'right': 80e3}, sm.Loads(tip_force=(-0.67, 0, 0)), tol=tol)


def test_a_numpy_tolerance_in_range_is_taken_as_a_float():
    st = sm.solve(ARM, {'right': 80e3}, sm.Loads(tip_force=(-0.67, 0, 0)), tol=np.float32(1e-6))
    assert st.converged and st.residual <= 1e-6


@pytest.mark.parametrize('kw', [dict(n=0), dict(n=-1), dict(n=2.5), dict(loads=None),
                                dict(protocol='fast')])
def test_ramp_arguments(kw):
    args = dict(loads=sm.Loads(), n=5) | kw
    with pytest.raises(sm.InputError):
        sm.ramp(ARM, {'right': 80e3}, args.pop('loads'), **args)


@pytest.mark.parametrize('pressures', [{'right': 'abc'}, {'right': [1, 2]}, ['0', '5e4'],
                                       [True, False], {'right': True}, 5, 'right',
                                       [0.0, np.nan], {'middle': 1.0}, [0.0, -1.0],
                                       [1.0, 2.0, 3.0]])
def test_pressures_must_be_numbers_in_pa(pressures):
    with pytest.raises(sm.InputError, match='pressure|channel'):
        sm.solve(ARM, pressures)


def test_solve_sequence_needs_a_sequence():
    with pytest.raises(sm.InputError, match='sequence'):
        sm.solve_sequence(ARM, 5)
    with pytest.raises(sm.InputError, match='loads'):
        sm.solve_sequence(ARM, [{'right': 1e3}], loads=5)


def test_a_cable_anchored_far_away_still_pulls():
    far = sm.solve(ARM, {'right': 60e3}, sm.Loads(cables=(sm.Cable(0.3, (1e300, 0, 0)),)))
    fixed = sm.solve(ARM, {'right': 60e3}, sm.Loads(tip_force=(0.3, 0, 0)))
    # 1e300 m away the line is parallel to +x: the same as a fixed 0.3 N force along +x.
    assert far.converged and np.linalg.norm(far.tip_position - fixed.tip_position) < 1e-9


@pytest.mark.parametrize('make', [
    lambda: sm.Cable('a', (0, 0, 0)), lambda: sm.Cable(1.0, 'abc'),
    lambda: sm.Friction('a', (1, 0, 0)), lambda: sm.Loads(cables=None),
    lambda: sm.Loads(cables=sm.Cable(1, (0, 0, 1))), lambda: sm.Loads(gravity='123'),
    lambda: sm.Loads(tip_force=(1, 2)), lambda: sm.Loads(tip_force=(True, 0, 0)),
    lambda: sm.PointForce(1.7, (0, 0, 1)), lambda: sm.loads_from_mapping([1, 2]),
    lambda: sm.loads_from_mapping('gravity'),
    lambda: sm.loads_from_mapping({'point_forces': [{'plate': 1.7, 'force': [0, 0, 1]}]}),
    lambda: sm.loads_from_mapping({'cables': {'tension': 1}}),
])
def test_bad_loads_are_typed_errors(make):
    with pytest.raises(sm.InputError):
        make()


@pytest.mark.parametrize('mapping, key', [
    (_arm(channels=['left', 'left', 'right']), 'channels'),
    (_arm(channels=['left', 'right', 'extra']), 'channels'),
    (_arm(channels=5), 'channels'),
    (_arm(seg={'plates': 'three'}), 'plates'),
    (_arm(seg={'plates': [0, float('nan'), 0.2]}), 'plates'),
    (_arm(seg={'plates': 10 ** 9}), 'plates'),
    (_arm(seg={'plate_mass': 'heavy'}), 'plate_mass'),
    (_arm(seg={'pair': {'width': 0.03, 'y': 0.0035}}), 'pair.y'),
    (_arm(actuator_law='mckibben'), 'actuator_law'),
    ({'name': 'x', 'segments': [{'length': 0.2, 'actuators': [
        {'x': 0.01, 'y': 0, 'channel': None}, {'x': -0.01, 'y': 0, 'channel': 'b'}]}]},
     'channel'),
])
def test_bad_arm_files_are_config_errors_naming_the_key(mapping, key):
    with pytest.raises(sm.ConfigError, match=key.replace('.', r'\.')):
        sm.arm_from_mapping(mapping)


def test_a_converged_multi_segment_state_holds_no_nan(arms):
    st = sm.solve(arms['planar_two_segment'], {'base_right': 60e3, 'tip_right': 30e3},
                  sm.Loads(tip_force=(-0.3, 0, 0)))
    assert st.converged
    for name in ('backbone', 'rotations', 'stretch', 's_curvature', 'internal_moment',
                 'axial_force', 'strains', 'forces', 'curvature', 'bend_angle'):
        assert np.isfinite(getattr(st, name)).all(), name


def _design(*args):
    return subprocess.run([sys.executable, '-m', 'softarm_model.cli.design', *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize('args', [['workspace', '--n', '0'], ['workspace', '--n', '3'],
                                  ['workspace', '--n', '-5'], ['workspace', '--processes', '0'],
                                  ['workspace', '--seed', '-1'],
                                  ['tip-paths', '--channel', 'middle'],
                                  ['tip-paths', '--loads', 'nan'],
                                  ['capacity', '--arms', 'spatial_40mm'],
                                  ['capacity', '--arms', 'no_such_arm']])
def test_softarm_design_refuses_bad_options_in_one_line(tmp_path, args):
    res = _design('--out', str(tmp_path / 'out'), *args)
    assert res.returncode == 2 and 'Traceback' not in res.stderr and 'exists' not in res.stderr
    assert len([x for x in res.stderr.splitlines() if 'error' in x]) == 1, res.stderr


@pytest.mark.parametrize('cmd', [
    ['softarm_ros.synthetic', '/tmp/softarm_unused_log', '--arm', 'planar_30mm',
     '--channels', 'middle'],
    ['softarm_ros.synthetic', '/tmp/softarm_unused_log', '--arm', 'no_such_arm',
     '--channels', 'right'],
    ['softarm_ros.player', '/tmp/softarm_no_such_log'],
    ['softarm_ros.player', '/tmp/softarm_no_such_log', '--rate', '0'],
])
def test_the_other_clis_fail_in_one_line(cmd):
    res = subprocess.run([sys.executable, '-m', *cmd], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2 and 'Traceback' not in res.stderr, res.stderr
    assert res.stderr.strip().count('\n') == 0 and 'error' in res.stderr


# ------------------------------------------------------------ issue 12/13 APIs (hostile pass)

@pytest.mark.parametrize('kw, match', [
    (dict(target_tip=['a', 'b', 'c']), 'target_tip'),
    (dict(target_tip=['0', '0', '0.2']), 'target_tip'),
    (dict(target_tip=[1e200, 0.0, 0.2]), '1000 arm lengths'),
    (dict(channels=5), 'channels'),
    (dict(seed=-1), 'seed'),
    (dict(steps=1.7), 'steps'),
    (dict(tol=True), 'tol'),
    (dict(max_starts=True), 'max_starts'),
    (dict(loads='x'), 'loads'),
    (dict(p_bounds=(0.0, 2e5)), 'p_max'),
    (dict(channels=['right'], start=[1e6, 0.0]), 'start pressures'),
])
def test_inverse_rejects_bad_arguments_with_typed_errors(kw, match):
    arm = sm.load_arm('planar_30mm')
    kw = {'target_tip': [0.1, 0.0, 0.1]} | kw
    with pytest.raises(sm.InputError, match=match):
        sm.inverse(arm, **kw)


def test_inverse_keeps_the_callers_bounds_and_fixed_channels():
    arm = sm.load_arm('planar_30mm')
    target = sm.solve(arm, [0.0, 60e3]).tip_position
    assert sm.inverse(arm, target, p_bounds=(1.0, 1e5)).pressures.min() >= 1.0
    r = sm.inverse(arm, target, channels=['right'], start=[0.7, 0.0])
    assert r.pressures[0] == 0.7
    assert sm.inverse(arm, target).pressures[0] == 0.0       # at the 0 Pa bound: exactly 0


def test_tip_covariance_rejects_what_it_cannot_compute():
    import dataclasses
    arm = sm.load_arm('planar_30mm')
    st = sm.solve(arm, [0.0, 60e3], sensitivities=True)
    for bad in ('abc', True, {'a': 1}, [1.0, -1.0]):
        with pytest.raises(sm.InputError, match='pressure_variance'):
            sm.tip_covariance(st, bad)
    for bad in ('abc', -np.eye(3), np.diag([1.0, -1.0, 1.0])):
        with pytest.raises(sm.InputError, match='positive semi-definite'):
            sm.tip_covariance(st, 0.0, bad)
    with pytest.raises(sm.InputError, match='check'):
        sm.tip_covariance(st, 1.0, check='no')
    failed = sm.solve(arm, [0.0, 60e3], sm.Loads(tip_force=(0.0, 0.0, -1e6)),
                      sensitivities=True)
    with pytest.raises(sm.InputError, match='without equilibrium'):
        sm.tip_covariance(failed, 1.0)
    fixed = dataclasses.replace(sm.load_arm('spatial_40mm'), bend_plane='fixed')
    fs = sm.solve(fixed, [0, 0, 5e4, 0, 0, 0], sensitivities=True)
    with pytest.raises(sm.InputError, match='no tip-force sensitivity'):
        sm.tip_covariance(fs, 1e6, 0.01 * np.eye(3))


def test_calibration_block_errors_name_the_field(tmp_path):
    import yaml
    data = yaml.safe_load(open(sm.bundled_arm_path('planar_30mm')))
    for block, key in (({'channels': {'left': {'gain': float('nan')}}},
                        'calibration.channels.left.gain'),
                       ({'channels': False}, 'calibration.channels'),
                       ({'channels': []}, 'calibration.channels')):
        path = tmp_path / 'arm.yaml'
        path.write_text(yaml.safe_dump(data | {'calibration': block}))
        with pytest.raises(sm.ConfigError, match=key.replace('.', r'\.')):
            sm.load_arm(path)


def test_integers_beyond_float_range_are_typed_errors():
    """Python integers too large for a float (10**400) are refused as not finite, with the
    parameter's name, not an OverflowError (found by a hostile pass)."""
    arm = sm.load_arm('planar_30mm')
    for make in (lambda: sm.Loads(tip_force=(10 ** 400, 0, 0)),
                 lambda: sm.Loads(gravity=(0, 0, -10 ** 400)),
                 lambda: sm.Cable(10 ** 400, (0.0, 0.0, 1.0)),
                 lambda: sm.solve(arm, {'left': 10 ** 400}),
                 lambda: sm.solve(arm, [10 ** 400, 0]),
                 lambda: sm.solve(arm, np.array([10 ** 400, 0], dtype=object))):
        with pytest.raises(sm.InputError, match='finite'):
            make()


def test_output_folders_are_written_whole_and_never_replace_what_they_must_not(
        tmp_path, monkeypatch):
    """cli.output_folder: the current folder, one above it, and one holding the input are
    refused; a dangling link counts as existing and is replaced, not followed; a failed
    body leaves nothing; a folder that appears during the run is not overwritten; the
    result has a plain mkdir's permissions."""
    import os

    from softarm_model.cli import common as cli
    monkeypatch.chdir(tmp_path)

    def run(out, force=False, inputs=(), body=None):
        with cli.output_folder(Path(out), force, inputs=inputs) as tmp:
            (tmp / 'x').write_text('new')
            if body:
                body()
    for out in ('.', '..', str(tmp_path)):
        with pytest.raises(sm.InputError, match='current folder or one above'):
            run(out, force=True)
    (tmp_path / 'bag').mkdir()
    with pytest.raises(sm.InputError, match='holds the input'):
        run('bag', force=True, inputs=('bag/log.mcap',))
    os.symlink(tmp_path / 'nowhere', 'link')
    with pytest.raises(sm.InputError, match='exists; give --force'):
        run('link')
    run('link', force=True)
    assert not os.path.islink('link') and (tmp_path / 'link' / 'x').read_text() == 'new'
    assert not (tmp_path / 'nowhere').exists()

    def boom():
        raise RuntimeError('the run failed')
    with pytest.raises(RuntimeError):
        run('out', body=boom)
    assert sorted(os.listdir(tmp_path)) == ['bag', 'link']
    with pytest.raises(sm.InputError, match='appeared during the run'):
        run('out', body=lambda: (tmp_path / 'out').mkdir())
    assert list((tmp_path / 'out').iterdir()) == []      # the other one, untouched
    run('fresh')
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / 'fresh').stat().st_mode & 0o777 == 0o777 & ~umask
    assert not [p for p in os.listdir(tmp_path) if p.startswith('.')]


@pytest.mark.parametrize('make, message', [
    (lambda: sm.Cable(-1, (0, 0, 1)), 'Cable.tension must be finite and in [0, inf] [N], got -1'),
    (lambda: sm.Cable(float('nan'), (0, 0, 1)),
     'Cable.tension must be finite and in [0, inf] [N], got nan'),
    (lambda: sm.Cable(True, (0, 0, 1)), 'Cable.tension must be a number [N], got True'),
    (lambda: sm.Cable(1, (0, 0)), 'Cable.anchor must be 3 numbers, got (0, 0)'),
    (lambda: sm.PointForce(1.5, (0, 0, 1)),
     'PointForce.plate must be an integer in [-1000000, 1000000], got 1.5'),
    (lambda: sm.PointForce(10 ** 7, (0, 0, 1)),
     'PointForce.plate must be an integer in [-1000000, 1000000], got 10000000'),
    (lambda: sm.PointForce(0, (0, 1)), 'PointForce.force must be 3 numbers, got (0, 1)'),
    (lambda: sm.Friction(-0.1, (1, 0, 0)), 'Friction.mu must be finite and in [0, inf], got -0.1'),
    (lambda: sm.Friction(0.1, (0, 0, 0)), 'Friction.direction must be a non-zero vector'),
    (lambda: sm.Friction(0.1, (1, 0, 0), g=-1),
     'Friction.g must be finite and in [0, inf] [m/s^2], got -1'),
])
def test_load_items_name_the_field_its_range_and_unit(make, message):
    """Each load item's check names the field, the allowed range and the unit, verbatim
    (mutation testing: a message changed or a bound moved went unnoticed)."""
    with pytest.raises(sm.InputError) as err:
        make()
    assert str(err.value) == message


def test_load_items_at_their_bounds_are_kept_and_normalized():
    """The bounds themselves are allowed (tension 0 N, plate +-1e6, mu 0, g 0), values are
    stored as floats / ints, and the friction direction is normalized (Eq. 30's tip load
    mu m g / 2 along it: 0.2 x 2 kg x 9.81 / 2 = 1.962 N)."""
    c = sm.Cable(0, [1, 2, 3])
    assert c == sm.Cable(0.0, (1.0, 2.0, 3.0)) and type(c.tension) is float
    assert type(c.anchor) is tuple and all(type(v) is float for v in c.anchor)
    assert sm.PointForce(-10 ** 6, (0, 0, 1)).plate == -10 ** 6
    assert sm.PointForce(10 ** 6, (0, 0, 1)).plate == 10 ** 6
    f = sm.Friction(0.2, (3, 4, 0))
    assert f.direction == (0.6, 0.8, 0.0) and f.g == 9.81
    np.testing.assert_allclose(f.tip_force(2.0), [1.1772, 1.5696, 0.0], rtol=1e-15)
    assert np.linalg.norm(f.tip_force(2.0)) == pytest.approx(1.962, rel=1e-12)
    assert sm.Friction(0.0, (1, 0, 0), g=0.0).tip_force(1.0).tolist() == [0.0, 0.0, 0.0]
