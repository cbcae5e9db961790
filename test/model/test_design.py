# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Arm files: the bundled designs and validation errors that name file, key and allowed values."""
import math

import numpy as np
import pytest
import yaml

import softarm_model as sm

BASE = {'name': 't', 'segments': [{'length': 0.2, 'plates': 3, 'pair': {'width': 0.03}}]}


def test_bundled_arms_match_the_paper(arms):
    assert set(arms) >= {'planar_20mm', 'planar_30mm', 'planar_40mm', 'planar_50mm',
                         'planar_60mm', 'planar_two_segment', 'spatial_40mm',
                         'four_segment_40mm', 'four_segment_tapered'}
    for w in (20, 30, 40, 50, 60):
        arm = arms[f'planar_{w}mm']
        assert arm.planar and arm.channels == ('left', 'right')
        assert arm.length == pytest.approx(0.235) and arm.n_plates == 7
        xs = sorted({a.x for a in arm.segments[0].actuators})
        assert xs == pytest.approx([-w / 2000, w / 2000])
        assert np.allclose(arm.plate_s, np.linspace(0, 0.235, 7))
    two = arms['planar_two_segment']
    assert two.mass == pytest.approx(0.120) and two.length == pytest.approx(0.47)
    assert two.channels == ('base_left', 'base_right', 'tip_left', 'tip_right')
    sp = arms['spatial_40mm']
    assert not sp.planar and sp.channels == tuple(f'a{i}' for i in range(1, 7))
    assert sp.mass == pytest.approx(0.062)
    for k, a in enumerate(sp.segments[0].actuators):
        assert math.atan2(a.y, a.x) == pytest.approx(math.radians(60 * k) - (
            2 * math.pi if k > 3 else 0))
        assert math.hypot(a.x, a.y) == pytest.approx(0.020)
    taper = arms['four_segment_tapered']
    widths = [2 * max(a.x for a in s.actuators) for s in taper.segments]
    assert widths == pytest.approx([0.05, 0.04, 0.03, 0.02]) and taper.length == pytest.approx(0.5)


def test_mapping_and_file_load_the_same(tmp_path):
    path = tmp_path / 'arm.yaml'
    path.write_text(yaml.safe_dump(BASE))
    assert sm.load_arm(path) == sm.load_arm(BASE)


@pytest.mark.parametrize('patch,pattern', [
    ({'colour': 'red'}, r"arm.yaml: colour: unknown key 'colour'; allowed: \["),
    ({'segments': [{'length': -0.1, 'pair': {'width': 0.03}}]},
     r'segments\[0\].length: must be > 0'),
    ({'segments': [{'length': 0.2, 'pair': {'width': 0.03}, 'stiff': 1}]},
     r"segments\[0\].stiff: unknown key 'stiff'"),
    ({'segments': [{'length': 0.2, 'actuators': [{'x': 0.01, 'y': 0, 'channel': 'a'},
                                                 {'x': 0.01, 'y': 0, 'channel': 'b'}]}]},
     r'coincide'),
    ({'planar': False, 'segments': [{'length': 0.2, 'actuators': [
        {'x': 0.01, 'y': 0.01, 'channel': 'a'}, {'x': -0.01, 'y': -0.01, 'channel': 'b'},
        {'x': 0.02, 'y': 0.02, 'channel': 'c'}]}]}, r'one line'),
    ({'channels': ['left']}, r"channels \['right'\] not in channels"),
    ({'planar': 'maybe'}, r'planar: must be true, false or auto'),
    ({'actuator_law': {'type': 'piezo'}}, r"actuator_law.type: unknown type 'piezo'"),
    ({'segments': [{'length': 0.2, 'plates': [0.0, 0.3], 'pair': {'width': 0.03}}]},
     r'plates: plate positions must increase'),
    ({'segments': [{'length': 0.2, 'pair': {'width': 0.03}, 'ring': {'radius': 0.02}}]},
     r'exactly one of actuators, ring, pair'),
    ({'segments': []}, r'segments: must be a non-empty list'),
    ({'planar': True, 'segments': [{'length': 0.2, 'actuators': [
        {'x': 0.01, 'y': 0.01, 'channel': 'a'}, {'x': -0.01, 'y': 0.0, 'channel': 'b'}]}]},
     r'mirrored'),
])
def test_validation_errors_name_file_key_and_allowed(tmp_path, patch, pattern):
    data = dict(BASE, **patch)
    path = tmp_path / 'arm.yaml'
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(sm.ConfigError, match=pattern) as err:
        sm.load_arm(path)
    assert str(path) in str(err.value)
    assert isinstance(err.value, ValueError)


def test_unreadable_and_bad_yaml(tmp_path):
    with pytest.raises(sm.ConfigError, match='cannot read'):
        sm.load_arm(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('segments: [')
    with pytest.raises(sm.ConfigError, match='invalid YAML'):
        sm.load_arm(bad)
    with pytest.raises(sm.ConfigError, match="no bundled arm 'nope'"):
        sm.load_arm('nope')


def test_designs_are_immutable(arms):
    arm = arms['planar_30mm']
    with pytest.raises(AttributeError):
        arm.name = 'x'
    with pytest.raises(AttributeError):
        arm.segments[0].length = 1.0
