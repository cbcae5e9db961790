# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Corrupt logs: every case gives a clear error with a non-zero exit, or keeps what is
readable and says what was lost (issue 10).  Logs are generated into tmp_path."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

import softarm_model as sm
from conftest import ROOT
from softarm_ros import bagio
from softarm_ros.replay import LogError, read_log
from softarm_ros.synthetic import Perturbations, Protocol, generate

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


# ------------------------------------------------ outputs: written whole, never mixed or lost

def test_an_existing_report_folder_is_refused_and_replaced_whole_with_force(clean, tmp_path):
    out = tmp_path / 'r'
    out.mkdir()
    (out / 'old_plot.png').write_bytes(b'old')
    line = _one_line_error(_cli(clean, '--arm', 'planar_30mm', '--out', out))
    assert 'exists; give --force' in line and (out / 'old_plot.png').exists()
    res = _cli(clean, '--arm', 'planar_30mm', '--out', out, '--force')
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ['samples.csv', 'summary.json']
    assert sorted(p.name for p in tmp_path.iterdir()) == ['r']      # no partial folder


def test_a_failed_replay_leaves_nothing_behind(tmp_path):
    not_a_log = tmp_path / 'x.mcap'
    not_a_log.write_text('hello')
    _one_line_error(_cli(not_a_log, '--arm', 'planar_30mm', '--out', tmp_path / 'r'))
    assert sorted(p.name for p in tmp_path.iterdir()) == ['x.mcap']


def _calibrate(*args):
    scene = Path(args[0]).parent / 'scene.yaml'
    scene.write_text('cables: [{tension: 0.67, anchor: [-0.3, 0.0, 0.235]}]\n')
    return subprocess.run([sys.executable, '-m', 'softarm_ros.calibrate', *map(str, args),
                           '--arm', 'planar_30mm', '--scene', str(scene), '--fit', 'offsets',
                           '--no-plots', '--max-samples', '20'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_calibration_refuses_a_cut_log_and_one_whose_clock_runs_backwards(clean, tmp_path):
    """A cut MCAP once calibrated with exit 0 and no warning; a log whose time runs
    backwards reported gain 1.46 as identified.  Both are refused (exit 1, one line) and
    leave no output; --allow-damaged fits with warnings and exit 1."""
    data = next(clean.glob('*.mcap')).read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])

    def backwards(topic, msg, k):
        if hasattr(msg, 'header') and k % 7 == 3:
            msg.header.stamp.sec -= 1
        return msg
    back = _rewrite(clean, tmp_path / 'back', backwards)
    for log, why in ((cut, 'log damaged'), (back, 'clock ran backwards')):
        res = _calibrate(log, '--out', tmp_path / 'cal')
        lines = [x for x in res.stderr.splitlines() if x]
        assert res.returncode == 1 and len(lines) == 1 and why in lines[0], res.stderr
        assert 'refused' in lines[0] and not (tmp_path / 'cal').exists()
    res = _calibrate(cut, '--out', tmp_path / 'cal', '--allow-damaged')
    assert res.returncode == 1 and 'WARNING: fitted a damaged log' in res.stdout, res.stderr
    assert (tmp_path / 'cal' / 'calibrated_arm.yaml').exists()
    import json
    report = json.loads((tmp_path / 'cal' / 'calibration.json').read_text())
    assert report['log_damage'] and 'damaged' in report['log_damage'][0]
    # An existing output folder (last week's calibration) is not overwritten silently.
    again = _calibrate(clean, '--out', tmp_path / 'cal')
    assert again.returncode == 2 and 'give --force' in again.stderr
    assert 'damaged' in (tmp_path / 'cal' / 'calibration.json').read_text()
    forced = _calibrate(clean, '--out', tmp_path / 'cal', '--force')
    assert forced.returncode == 0, forced.stderr + forced.stdout
    assert json.loads((tmp_path / 'cal' / 'calibration.json').read_text())['log_damage'] == []
    assert sorted(p.name for p in (tmp_path / 'cal').iterdir()) == [
        'calibrated_arm.yaml', 'calibration.json']


# ------------------------------------------------- one line and exit 2, never a traceback

@pytest.mark.parametrize('value', ['9.81', "['a', 0, 0]", '[true, 0, 0]',
                                   "['-9.81', '0', '0']", '[0, 0]', '[0, 0, .nan]'])
def test_list_parameters_are_strict_numbers(clean, tmp_path, value):
    """gravity: 9.81 and ['a', 0, 0] raised TypeError; [true, 0, 0] and strings were
    taken as numbers.  Each is a one-line error naming the file and the key."""
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    arm_config: planar_30mm\n'
                      f'    gravity: {value}\n')
    line = _one_line_error(_cli(clean, '--params', params, '--out', tmp_path / 'r'))
    assert 'p.yaml' in line and 'gravity' in line and 'list of 3 finite numbers' in line


@pytest.mark.parametrize('key, value', [('tolerance', '1.0e-3'), ('steps', 'true'),
                                        ('publish_backbone', '1'), ('max_rate_hz', "'100'")])
def test_scalar_parameters_are_strict_and_in_range(clean, tmp_path, key, value):
    """The tolerance range is sm.TOL_RANGE (the node once accepted 1e-2, which every solve
    then refused); a bool is not an integer, 1 is not a bool, a string is not a number."""
    params = tmp_path / 'p.yaml'
    params.write_text(f'/**:\n  ros__parameters:\n    {key}: {value}\n')
    res = _cli(clean, '--arm', 'planar_30mm', '--params', params, '--out', tmp_path / 'r')
    line = _one_line_error(res)
    assert res.returncode == 2 and key in line


def test_the_bag_path_dot_is_a_one_line_error(tmp_path):
    res = subprocess.run([sys.executable, '-m', 'softarm_ros.replay.cli', '.', '--arm',
                          'planar_30mm', '--quiet'], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2 and 'empty log directory' in _one_line_error(res)
    assert list(tmp_path.parent.glob(f'.{tmp_path.name}_replay.*')) == []


def test_zero_mocap_noise_on_a_planar_arm_and_absurd_variances(clean, tmp_path):
    """--mocap-sigma-mm 0 on a planar arm raised LinAlgError (the predicted covariance has
    no out-of-plane spread); a FluidPressure variance of 1e300 raised it too, or reported
    sigma 3.6e147 mm as '99.7 % inside'.  Now: the ellipsoid test over the covariance's
    support, and readings declaring a variance beyond 1e10 Pa^2 rejected and counted."""
    res = _cli(clean, '--arm', 'planar_30mm', '--mocap-sigma-mm', '0', '--out', tmp_path / 'a')
    assert res.returncode == 0 and 'Traceback' not in res.stderr, res.stderr

    def absurd(topic, msg, k):
        if topic == '/pressure/right' and k % 2 == 0:
            msg.variance = 1e300
        return msg
    bad = _rewrite(clean, tmp_path / 'var', absurd)
    log = read_log(bad, ARM)
    n = sum(1 for _ in read_log(clean, ARM).series_t_ns) // 4      # right: half of cycles
    assert log.rejected_pressures >= n - 1
    res = _cli(bad, '--arm', 'planar_30mm', '--out', tmp_path / 'b')
    assert 'Traceback' not in res.stderr and res.returncode == 0, res.stderr
    import json
    s = json.loads((tmp_path / 'b' / 'summary.json').read_text())
    assert s['tip_sigma_mm_median'] < 10


def test_mahalanobis_distance_over_the_covariance_support():
    from softarm_ros.replay.run import mahalanobis2
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 3))
    cov = a @ a.T + 0.1 * np.eye(3)
    e = rng.normal(size=3)
    assert mahalanobis2(e, cov) == pytest.approx(e @ np.linalg.solve(cov, e), rel=1e-10)
    flat = np.diag([4.0, 0.0, 1.0])                 # a planar arm with no mocap noise
    assert mahalanobis2(np.array([2.0, 0.0, 1.0]), flat) == pytest.approx(2.0)
    assert mahalanobis2(np.array([2.0, 1e-6, 1.0]), flat) == np.inf
    assert np.isnan(mahalanobis2(e, np.full((3, 3), np.inf)))


# ------------------------------------------------------- damaged logs keep what is readable

def _flip(data: bytes, at: float, n: int = 64) -> bytes:
    out = bytearray(data)
    k = int(len(out) * at)
    for i in range(n):
        out[k + i] ^= 0xFF
    return bytes(out)


@pytest.mark.parametrize('at', [0.05, 1 / 3, 0.6])
def test_flipped_bytes_in_an_mcap_lose_only_the_damaged_messages(clean, tmp_path, at):
    """64 flipped bytes a third of the way in once kept 0 messages and said 'after
    -1700000000.00 s'.  The damaged records are skipped (the log's one chunk is walked
    record by record), every other message is kept, and the report names the log time of
    the damage.  Oracle: the intact log's samples, by stamp."""
    full = read_log(clean, ARM)
    src = next(clean.glob('*.mcap'))
    d = tmp_path / 'flipped'
    d.mkdir()
    (d / 'metadata.yaml').write_bytes((clean / 'metadata.yaml').read_bytes())
    (d / src.name).write_bytes(_flip(src.read_bytes(), at))
    log = read_log(d, ARM)
    assert log.truncated and 'log damaged: skipped' in log.truncated, log.truncated
    assert 'log time' in log.truncated and '-1700000000' not in log.truncated
    # 64 bytes hit at most 2 messages (each > 64 bytes): at most 2 frames or inputs lost.
    assert len(log.samples) >= len(full.samples) - 3
    kept = {s.stamp_ns: s for s in full.samples}
    for s in log.samples:
        np.testing.assert_array_equal(s.plates_world, kept[s.stamp_ns].plates_world)
    res = _cli(d, '--arm', 'planar_30mm', '--out', tmp_path / 'r')
    assert res.returncode == 0 and 'WARNING: log damaged' in res.stdout


def test_a_db3_cut_in_half_keeps_its_readable_rows(tmp_path):
    """A .db3 cut in half once gave nothing.  The rows on the pages still there are read
    one by one: the first half of the log survives, named in the report."""
    out = tmp_path / 'db'
    generate(ARM, SCENE, PROTOCOL, out, perturbations=NONE, storage='sqlite3')
    full = read_log(out, ARM)
    db = next(out.glob('*.db3'))
    cut = tmp_path / 'cut'
    cut.mkdir()
    (cut / 'metadata.yaml').write_bytes((out / 'metadata.yaml').read_bytes())
    (cut / db.name).write_bytes(db.read_bytes()[:db.stat().st_size // 2])
    log = read_log(cut, ARM)
    assert log.truncated and 'cut at byte' in log.truncated and 'missing rows' in log.truncated
    # Messages are stored in time order: half the pages hold about the first 40 % of the
    # samples (measured 46 %); each kept sample is the intact log's.
    assert 0.3 * len(full.samples) < len(log.samples) < 0.6 * len(full.samples)
    for a, b in zip(log.samples, full.samples):
        assert a.stamp_ns == b.stamp_ns and np.array_equal(a.plates_world, b.plates_world)


def test_an_mcap_without_metadata_yaml_is_not_labelled_damaged(clean, tmp_path):
    d = tmp_path / 'bare_dir'
    d.mkdir()
    src = next(clean.glob('*.mcap'))
    (d / src.name).write_bytes(src.read_bytes())
    log = read_log(d, ARM)
    assert log.truncated is None and len(log.samples) == len(read_log(clean, ARM).samples)


def test_input_mode_and_the_logs_topics_must_agree(clean, tmp_path):
    """--params with input_mode: array on a per-channel log once replayed normally, while
    the node given that file would see no input."""
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    input_mode: array\n')
    line = _one_line_error(_cli(clean, '--arm', 'planar_30mm', '--params', params,
                                '--out', tmp_path / 'r'))
    assert "input_mode 'array'" in line and 'would see no input' in line


def _multi_chunk(src, dst, compression):
    """``src``'s MCAP rewritten with 4 kB chunks (mcap's own writer)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer
    with open(next(src.glob('*.mcap')), 'rb') as f:
        items = list(make_reader(f).iter_messages())
    with open(dst, 'wb') as out:
        w = Writer(out, chunk_size=4000, compression=getattr(CompressionType, compression))
        w.start('ros2', 'rosbag2')
        sids, cids = {}, {}
        for sch, ch, msg in items:
            if sch.id not in sids:
                sids[sch.id] = w.register_schema(sch.name, sch.encoding, sch.data)
            if ch.id not in cids:
                cids[ch.id] = w.register_channel(ch.topic, ch.message_encoding, sids[sch.id],
                                                 ch.metadata)
            w.add_message(cids[ch.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        w.finish()
    return dst


@pytest.mark.parametrize('compression', ['NONE', 'ZSTD'])
def test_a_damaged_chunk_header_costs_that_chunk_not_the_ones_after_it(clean, tmp_path,
                                                                       compression):
    """A bit flipped in the second chunk's length, and the summary damaged (so the index
    cannot be used): the chunks after it are read (once taken as a cut last chunk, and 63
    of 660 messages kept with no word of damage).  Uncompressed, the damaged chunk's own
    messages are found inside it; compressed, that one chunk is lost and reported."""
    import struct
    path = _multi_chunk(clean, tmp_path / 'multi.mcap', compression)
    data = bytearray(path.read_bytes())
    chunks, pos = [], 8
    while pos + 9 <= len(data):
        n = int.from_bytes(data[pos + 1:pos + 9], 'little')
        if data[pos] == 0x06:
            chunks.append(pos)
        pos += 9 + n
    assert len(chunks) > 10
    p = chunks[1]
    data[p + 1:p + 9] = struct.pack('<Q', int.from_bytes(data[p + 1:p + 9], 'little') | 1 << 40)
    data[-30:-8] = bytes(22)                           # the footer: no summary to go by
    path.write_bytes(bytes(data))
    full = read_log(clean, ARM)
    log = read_log(path, ARM)
    assert log.truncated and 'log damaged: skipped' in log.truncated, log.truncated
    lost = len(full.samples) - len(log.samples)
    # One 4 kB chunk holds ~35 messages: at most a handful of mocap frames (7 poses each).
    assert lost <= (1 if compression == 'NONE' else 6), (lost, log.truncated)
    kept = {s.stamp_ns: s for s in full.samples}
    for s in log.samples:
        np.testing.assert_array_equal(s.plates_world, kept[s.stamp_ns].plates_world)


def test_a_db3_without_metadata_reports_the_rows_it_could_not_read(tmp_path):
    """Zeroed pages in the middle of a .db3 and no metadata.yaml (a crashed recording):
    the rows after the hole are read, and the hole is reported (was: the walk stopped
    without a word, and softarm-calibrate took the log as undamaged)."""
    out = tmp_path / 'db'
    generate(ARM, SCENE, PROTOCOL, out, perturbations=NONE, storage='sqlite3')
    full = read_log(out, ARM)
    db = next(out.glob('*.db3'))
    data = bytearray(db.read_bytes())
    page = int.from_bytes(data[16:18], 'big')
    n = len(data) // page
    for k in range(int(0.4 * n), int(0.6 * n)):
        data[k * page:(k + 1) * page] = bytes(page)
    bare = tmp_path / 'bare'
    bare.mkdir()
    (bare / db.name).write_bytes(bytes(data))
    log = read_log(bare, ARM)
    assert log.truncated and 'missing rows' in log.truncated, log.truncated
    assert 0.5 * len(full.samples) < len(log.samples) < len(full.samples)
    kept = {s.stamp_ns: s for s in full.samples}
    for s in log.samples:
        np.testing.assert_array_equal(s.plates_world, kept[s.stamp_ns].plates_world)
