# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Corrupt logs: every case gives a clear error with a non-zero exit, or keeps what is
readable and says what was lost (issue 10).  Logs are generated into tmp_path."""
import subprocess
import sys

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

import softarm_model as sm
from softarm_ros import bagio
from softarm_ros.replay import LogError, read_log
from softarm_ros.synthetic import Perturbations, Protocol, generate

from conftest import ROOT

ARM = sm.load_arm('planar_30mm')
SCENE = sm.Loads(cables=(sm.Cable(0.67, (-0.3, 0.0, 0.235)),))
PROTOCOL = Protocol(('right',), (80e3,), trials=2, ramp_s=1.0, hold_s=0.3, rest_s=0.2)
NONE = Perturbations(0, 0, 0, 0, 0, 0, 0)


@pytest.fixture(scope='module')
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp('logs') / 'clean'
    generate(ARM, SCENE, PROTOCOL, out, perturbations=NONE, tip_wrench=((0, 0, 0), (0, 0, 0)))
    return out


def _cli(*args):
    return subprocess.run([sys.executable, '-m', 'softarm_ros.replay.cli', *map(str, args),
                           '--quiet', '--no-plots', '--no-mcap', '--no-branch-check'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def _rewrite(src, dst, edit):
    """Copy log ``src`` to ``dst`` with ``edit(topic, msg, k) -> msg`` applied."""
    counts = {}
    with AnyReader([src], default_typestore=bagio.TYPESTORE) as rd, \
            bagio.BagWriter(dst) as w:
        for conn, t, raw in rd.messages():
            k = counts[conn.topic] = counts.get(conn.topic, -1) + 1
            w.write(conn.topic, t, edit(conn.topic, rd.deserialize(raw, conn.msgtype), k))
    return dst


def _one_line_error(res):
    assert res.returncode != 0, res.stdout
    lines = [x for x in res.stderr.strip().splitlines() if x]
    assert len(lines) == 1 and 'softarm-replay: error:' in lines[0], res.stderr
    assert 'Traceback' not in res.stderr
    return lines[0]


# ------------------------------------------------------------- truncated files: keep the prefix

@pytest.mark.parametrize('fraction', [0.1, 0.35, 0.6, 0.9])
def test_truncated_mcap_keeps_the_readable_prefix_and_says_what_was_lost(clean, tmp_path,
                                                                         fraction):
    full = read_log(clean, ARM)
    data = next(clean.glob('*.mcap')).read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:int(len(data) * fraction)])
    log = read_log(cut, ARM)
    assert log.truncated and 'damaged' in log.truncated and 'kept' in log.truncated
    n = len(log.samples)
    # The prefix: the first n samples of the whole log, identical (at 90 % the cut falls in
    # the summary section after the last message: nothing is lost but the index).
    assert 0 < n <= len(full.samples) and (n < len(full.samples) or fraction > 0.8)
    assert n > 0.5 * fraction * len(full.samples)      # at most one chunk tail is lost
    for a, b in zip(log.samples, full.samples[:n]):
        assert a.stamp_ns == b.stamp_ns and np.array_equal(a.plates_world, b.plates_world)
    res = _cli(cut, '--arm', 'planar_30mm', '--out', tmp_path / 'r')
    assert res.returncode == 0 and 'WARNING: log damaged' in res.stdout


def test_a_cut_rosbag2_directory_is_read_the_same_way(clean, tmp_path):
    d = tmp_path / 'dir'
    d.mkdir()
    src = next(clean.glob('*.mcap'))
    (d / 'metadata.yaml').write_bytes((clean / 'metadata.yaml').read_bytes())
    (d / src.name).write_bytes(src.read_bytes()[:len(src.read_bytes()) // 2])
    log = read_log(d, ARM)
    assert log.truncated and log.samples


def test_a_file_cut_before_any_message_is_an_error(clean, tmp_path):
    cut = tmp_path / 'head.mcap'
    cut.write_bytes(next(clean.glob('*.mcap')).read_bytes()[:200])
    with pytest.raises(LogError, match='no readable message'):
        read_log(cut, ARM)
    _one_line_error(_cli(cut, '--arm', 'planar_30mm', '--out', tmp_path / 'r'))


# -------------------------------------------------------------------------- bad values

def test_nan_pressures_are_counted_and_a_log_of_only_nan_fails(clean, tmp_path):
    def nan_all(topic, msg, k):
        if topic.startswith('/pressure/'):
            msg.fluid_pressure = float('nan')
        return msg
    bad = _rewrite(clean, tmp_path / 'nan', nan_all)
    log = read_log(bad, ARM)
    assert not log.samples and log.bad_pressures > 100
    line = _one_line_error(_cli(bad, '--arm', 'planar_30mm', '--out', tmp_path / 'r'))
    assert 'non-finite pressure' in line

    def nan_some(topic, msg, k):
        if topic == '/pressure/right' and k % 10 == 3:
            msg.fluid_pressure = float('nan')
        return msg
    some = read_log(_rewrite(clean, tmp_path / 'nan_some', nan_some), ARM)
    assert some.bad_pressures > 10 and len(some.samples) > 0
    assert all(np.isfinite(s.pressures).all() for s in some.samples)


@pytest.mark.parametrize('kind', ['nan', 'zero_quaternion'])
def test_unusable_mocap_frames_are_skipped_and_counted(clean, tmp_path, kind):
    def spoil(topic, msg, k):
        if topic == '/mocap/plate_3/pose' and k % 4 == 0:
            if kind == 'nan':
                msg.pose.position.x = float('nan')
            else:
                q = msg.pose.orientation
                q.x = q.y = q.z = q.w = 0.0
        return msg
    bad = _rewrite(clean, tmp_path / kind, spoil)
    full, log = read_log(clean, ARM), read_log(bad, ARM)
    assert log.bad_frames > 10
    assert len(log.samples) + log.bad_frames == len(full.samples)
    res = _cli(bad, '--arm', 'planar_30mm', '--out', tmp_path / 'r')
    assert res.returncode == 0 and 'bad frames' in res.stdout
    assert 'nan' not in res.stdout.split('all:')[1].split('\n')[0]


def test_nan_wrench_is_skipped_not_applied(clean, tmp_path):
    def spoil(topic, msg, k):
        if topic == '/tip_wrench' and k % 5 == 0:
            msg.wrench.force.x = float('nan')
        return msg
    log = read_log(_rewrite(clean, tmp_path / 'w', spoil), ARM)
    assert log.bad_wrenches > 5
    assert all(np.isfinite(s.loads.tip_force).all() for s in log.samples)


# --------------------------------------------------------------- wrong logs and options

def test_wrong_layout_names_the_missing_topics(clean, tmp_path):
    with pytest.raises(LogError, match='missing pressure topics'):
        read_log(clean, sm.load_arm('spatial_40mm'))
    line = _one_line_error(_cli(clean, '--arm', 'spatial_40mm', '--out', tmp_path / 'r'))
    assert '/pressure/a1' in line


@pytest.mark.parametrize('case', ['empty_dir', 'empty_file', 'no_metadata', 'not_a_log'])
def test_not_a_log_gives_one_line(tmp_path, case):
    p = tmp_path / case
    if case == 'empty_dir':
        p.mkdir()
    elif case == 'empty_file':
        p.write_bytes(b'')
    elif case == 'no_metadata':
        p.mkdir()
        (p / 'x.db3').write_bytes(b'not sqlite')
    else:
        p.write_text('hello')
    _one_line_error(_cli(p, '--arm', 'planar_30mm', '--out', tmp_path / 'r'))


@pytest.mark.parametrize('option', [('--tolerance', 'nan'), ('--tolerance', '-1'),
                                    ('--steps', '0'), ('--steps', 'x')])
def test_bad_options_exit_non_zero_with_one_line(clean, option):
    res = _cli(clean, '--arm', 'planar_30mm', *option)
    assert res.returncode == 2 and 'Traceback' not in res.stderr and option[0] in res.stderr


@pytest.mark.parametrize('text', ['a: [', '[1, 2]', 'tip_force: [1, 2]', 'wind: 3'])
def test_bad_scene_files_exit_non_zero_with_one_line(clean, tmp_path, text):
    scene = tmp_path / 'scene.yaml'
    scene.write_text(text)
    line = _one_line_error(_cli(clean, '--arm', 'planar_30mm', '--scene', scene,
                                '--out', tmp_path / 'r'))
    assert 'scene.yaml' in line
    _one_line_error(_cli(clean, '--arm', 'planar_30mm', '--scene', tmp_path / 'missing.yaml',
                         '--out', tmp_path / 'r'))


@pytest.mark.parametrize('text', ['bodies: [a, b]', 'wrench: 5', 'colour: red', 'x: ['])
def test_bad_topics_files_exit_non_zero_with_one_line(clean, tmp_path, text):
    topics = tmp_path / 'topics.yaml'
    topics.write_text(text)
    _one_line_error(_cli(clean, '--arm', 'planar_30mm', '--topics', topics,
                         '--out', tmp_path / 'r'))


def test_unwritable_output_fails_before_the_replay(clean, tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    line = _one_line_error(_cli(clean, '--arm', 'planar_30mm', '--out', blocker / 'report'))
    assert 'cannot write the report folder' in line


def test_debug_shows_the_traceback(tmp_path):
    res = subprocess.run([sys.executable, '-m', 'softarm_ros.replay.cli', str(tmp_path / 'no'),
                          '--arm', 'planar_30mm', '--debug'], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode != 0 and 'Traceback' in res.stderr and 'LogError' in res.stderr
