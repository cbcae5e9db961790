# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Logs: synthetic round trips, both storage formats and layouts, bad logs, the CLI, and the
player + node + monitor chain end to end."""
import json
import subprocess
import sys

import numpy as np
import pytest

import softarm_model as sm
from conftest import ROOT, ros_env
from softarm_ros import bagio
from softarm_ros.inputs import InputConfig
from softarm_ros.replay import LogError, TopicMap, read_log, replay, summarize
from softarm_ros.replay.tables import paper_table
from softarm_ros.synthetic import Perturbations, Protocol, generate

ARM = sm.load_arm('planar_30mm')
SCENE = sm.Loads(cables=(sm.Cable(0.67, (-0.3, 0.0, 0.235)),))
SHORT = Protocol(('right',), (80e3,), trials=1, ramp_s=1.0, hold_s=0.3, rest_s=0.2)
NONE = Perturbations(0, 0, 0, 0, 0, 0, 0)


def _log(tmp_path, name='log', pert=NONE, **kw):
    out = tmp_path / name
    generate(ARM, SCENE, SHORT, out, perturbations=pert, **kw)
    return out


def _run(path, arm=ARM, scene=SCENE, **kw):
    log = read_log(path, arm, inputs=InputConfig(scene=scene), **kw)
    res = replay(log, arm)
    return log, res, summarize(res, log)


def test_clean_log_replays_with_no_error(tmp_path):
    log, res, s = _run(_log(tmp_path))
    assert s['samples'] == len(log.samples) > 50 and s['failures'] == 0
    assert s['tip_error_mm'] < 0.01 and s['mean_error_mm'] < 0.01
    assert bagio.custom_metadata(tmp_path / 'log')['synthetic'] is True


def test_a_wrench_stamped_with_the_first_pressure_cycle_applies_to_it(tmp_path):
    """The generator writes the first wrench after the first pressures, at the same log
    time; that cycle was once solved with no load (its sample ~mm off).  Every input
    stamped at or before a cycle applies before it is solved: the first sample carries the
    recorded force, and the noiseless log matches the model (the generator's true arm
    carries that force at every sample) to the solver's tolerance."""
    path = _log(tmp_path, tip_wrench=((0.1, 0.0, 0.0), (0.0, 0.0, 0.0)))
    log, res, s = _run(path)
    assert log.samples[0].stamp_ns == log.start_ns
    np.testing.assert_array_equal(log.samples[0].loads.tip_force, (0.1, 0.0, 0.0))
    # Noise-free log: model = truth to ~1e-8 m; 0.01 mm leaves 1000x for the mocap's
    # float rounding and the solver tolerance.  The first sample once was mm off.
    assert res.tip_error[0] < 1e-5 and s['tip_error_mm'] < 0.01


def test_mocap_noise_is_recovered(tmp_path):
    sigma = 1e-3
    _l, _r, s = _run(_log(tmp_path, pert=Perturbations(0, 0, sigma, 0, 0, 0, 0, seed=3)))
    # Plate minus base-plate noise: sigma sqrt(2) per axis; mean norm 2 sqrt(2/pi) of that.
    expect = 1e3 * sigma * np.sqrt(2) * 2 * np.sqrt(2 / np.pi)
    assert s['mean_error_mm'] == pytest.approx(expect, rel=0.15)


def test_inflation_lag_shows_as_hysteresis(tmp_path):
    slow = Protocol(('right',), (90e3,), trials=1, ramp_s=3.0, hold_s=1.0, rest_s=0.5)
    out = tmp_path / 'lag'
    generate(ARM, SCENE, slow, out, perturbations=Perturbations(0, 0, 0, 0.3, 0.8, 0, 0))
    _l, res, s = _run(out)
    mid = [g for g in s['groups'] if g['pressure_kpa'] in (30.0, 40.0, 50.0)]
    top = [g for g in s['groups'] if g['pressure_kpa'] == 90.0]
    assert min(g['tip_error_mm'] for g in mid) > 2 * top[0]['steady_tip_error_mm']
    assert s['tip_error_mm'] > 1.0


def test_paper_table_averages_inflation_and_deflation_as_the_paper_does(tmp_path):
    """Tables 1-3 as defined: the model at each level against the trial-averaged shape.
    With lag only (no noise), inflation and deflation sit on either side of the model at
    40 kPa; their average is far closer than the per-sample mean (the issue: about half).
    On a log with nothing injected the table is ~0: the band of +-2.5 kPa around a level
    only adds the second-order error of averaging shapes over it (measured 0.002-0.05 mm,
    largest at 0 kPa where the law's slope changes fastest; bound 0.1 mm)."""
    slow = Protocol(('right',), (90e3,), trials=2, ramp_s=3.0, hold_s=1.0, rest_s=0.5)
    lag = tmp_path / 'lag'
    generate(ARM, SCENE, slow, lag, perturbations=Perturbations(0, 0, 0, 0.3, 0.8, 0, 0))
    log, res, s = _run(lag)
    table = paper_table(res, log, ARM)
    row = {g['pressure_kpa']: g for g in table['rows']}
    assert sorted(row) == [0.0, 40.0, 80.0] and row[40.0]['trials'] == 2
    mid = [g for g in s['groups'] if g['pressure_kpa'] == 40.0][0]
    assert row[40.0]['tip_error_mm'] < 0.5 * mid['tip_error_mm']
    assert table['loads'][0]['tip_error_mm'] == pytest.approx(
        np.mean([row[k]['tip_error_mm'] for k in (0.0, 40.0, 80.0)]))
    clean_log, clean_res, _s = _run(_log(tmp_path, 'clean'))
    clean = paper_table(clean_res, clean_log, ARM)
    assert len(clean['rows']) == 3
    assert max(g['tip_error_mm'] for g in clean['rows']) < 0.1


def test_the_95_percent_ellipsoid_holds_95_percent_when_noise_is_all_there_is(tmp_path):
    """A log whose only errors are the sensor noises (0.275 kPa pressure, 0.2 kPa
    quantization, 0.3 mm motion capture): the measured tip must fall inside the 95 %
    ellipsoid of the predicted covariance (first order, pressure_variance default) plus the
    measurement's in 95 % of 570 samples.  Binomial sd 0.9 %: bounds 92-97.5 % (measured
    95.1 % and 94.4 % for two seeds).  A log with the bundled lag and gain errors is far
    outside: the ellipsoid says when the model, not the sensors, is wrong."""
    proto = Protocol(('right',), (80e3,), trials=3, ramp_s=1.5, hold_s=0.5, rest_s=0.3)
    noise = Perturbations(lag_inflate_s=0, lag_deflate_s=0, channel_gain_sigma=0,
                          actuator_jitter_m=0, seed=3)
    generate(ARM, SCENE, proto, tmp_path / 'noise', perturbations=noise)
    _l, res, s = _run(tmp_path / 'noise')
    assert s['samples'] == 570 and 0.92 <= s['inside_95_fraction'] <= 0.975
    assert res.tip_sigma.shape == (570, 3) and np.nanmedian(res.tip_sigma[:, 0]) > 1e-4
    generate(ARM, SCENE, proto, tmp_path / 'lag', perturbations=Perturbations(seed=3))
    _l, _r, lag = _run(tmp_path / 'lag')
    assert lag['inside_95_fraction'] < 0.5


def test_regression_and_orthogonal_r2_of_the_bend_plane():
    """Points on y = 0.5 x plus a known perpendicular offset pattern: the orthogonal R^2 is
    1 - SS_perp/SS_total and the regression R^2 the squared correlation, both by hand."""
    from softarm_ros.replay import metrics
    t = np.linspace(0, 0.1, 7)
    e = 1e-3 * np.array([1, -1, 1, -1, 1, -1, 0])
    d, n = np.array([2, 1]) / np.sqrt(5), np.array([-1, 2]) / np.sqrt(5)
    pts = t[:, None] * d + e[:, None] * n
    direction, r2, rmse = metrics.bend_plane_fit(pts)
    assert direction == pytest.approx(np.arctan2(1, 2), abs=1e-2)
    q = pts - pts.mean(axis=0)
    assert r2 == pytest.approx(1 - np.sum((q @ n) ** 2) / np.sum(q ** 2), rel=1e-3)
    assert metrics.regression_r2(pts) == pytest.approx(np.corrcoef(pts.T)[0, 1] ** 2)
    along_y = np.c_[e, t]              # a plane along y: regression R^2 collapses
    assert metrics.bend_plane_fit(along_y)[1] > 0.99 > 0.5 > metrics.regression_r2(along_y)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('layout', ['pose_stamped', 'pose_array'])
def test_storage_formats_and_layouts_agree(tmp_path, storage, layout):
    pert = Perturbations(seed=5)
    _l, ref, _s = _run(_log(tmp_path, 'ref', pert))
    _l, res, _s = _run(_log(tmp_path, 'x', pert, storage=storage, layout=layout))
    assert np.allclose(res.tip_error, ref.tip_error, atol=1e-12, equal_nan=True)


def test_bare_mcap_file_reads(tmp_path):
    path = _log(tmp_path)
    bare = next(path.glob('*.mcap'))
    _l, _r, s = _run(bare)
    assert s['tip_error_mm'] < 0.01


def _write(path, fn, storage='mcap'):
    with bagio.BagWriter(path, storage) as bag:
        fn(bag)
    return path


def test_missing_topics_are_listed(tmp_path):
    def only_pressure(bag):
        for ch in ARM.channels:
            bag.fluid_pressure(f'/pressure/{ch}', 1, 0.0)
    path = _write(tmp_path / 'nomocap', only_pressure)
    with pytest.raises(LogError, match=r"missing measurement topics.*pose topics in the log"):
        read_log(path, ARM)

    def only_mocap(bag):
        bag.pose_array('/mocap/plates', 1, 'mocap', np.tile([0, 0, 0, 0, 0, 0, 1.0], (7, 1)))
    path = _write(tmp_path / 'nopress', only_mocap)
    with pytest.raises(LogError, match=r"missing pressure topics: \['/pressure/left'.*"
                                       r"the log has \['/mocap/plates'\]"):
        read_log(path, ARM)


def test_wrong_message_type_is_named(tmp_path):
    def wrong(bag):
        bag.pose_stamped('/pressure/left', 1, 'x', [0, 0, 0, 0, 0, 0, 1.0])
        bag.fluid_pressure('/pressure/right', 1, 0.0)
        bag.pose_array('/mocap/plates', 1, 'mocap', np.tile([0, 0, 0, 0, 0, 0, 1.0], (7, 1)))
    with pytest.raises(LogError, match=r"'/pressure/left' has type geometry_msgs/msg/"
                                       r"PoseStamped; expected sensor_msgs/msg/FluidPressure"):
        read_log(_write(tmp_path / 'wrong', wrong), ARM)


def test_unknown_body_names(tmp_path):
    path = _log(tmp_path)
    bodies = TopicMap(bodies=tuple((k, f'/vrpn/body{k}/pose') for k in range(7)))
    with pytest.raises(LogError, match=r"missing measurement topics: \['/vrpn/body0/pose'"):
        read_log(path, ARM, bodies)
    with pytest.raises(LogError, match=r'names plates \[9\]'):
        read_log(path, ARM, TopicMap(bodies=((9, '/x'),)))


def test_empty_log(tmp_path):
    path = _write(tmp_path / 'empty', lambda bag: None)
    with pytest.raises(LogError, match='empty log'):
        read_log(path, ARM)


def test_clock_jumps_are_reported(tmp_path):
    def jumpy(bag):
        for k, stamp in enumerate([5, 6, 7, 3, 8]):
            t = k * 10_000_000
            for ch in ARM.channels:
                bag.write(f'/pressure/{ch}', t, bagio._T['sensor_msgs/msg/FluidPressure'](
                    header=bagio._header(stamp * 10 ** 9, ''), fluid_pressure=0.0,
                    variance=0.0))
            free = sm.solve(ARM, [0.0, 0.0]).plate_poses
            bag.pose_array('/mocap/plates', t + 1, 'mocap', free)
    log = read_log(_write(tmp_path / 'jumps', jumpy), ARM)
    assert log.clock_jumps == 2 and len(log.samples) == 5


def test_truncated_log_keeps_what_was_read(tmp_path):
    path = _log(tmp_path, 'trunc', storage='sqlite3')
    full = read_log(path, ARM)
    db = next(path.glob('*.db3'))
    import sqlite3
    con = sqlite3.connect(db)
    con.execute('UPDATE messages SET data = X\'00\' WHERE id > (SELECT MAX(id) / 2 FROM '
                'messages)')
    con.commit()
    con.close()
    part = read_log(path, ARM)
    assert part.truncated and 'do not deserialize' in part.truncated
    assert 0 < len(part.samples) < len(full.samples)
    for a, b in zip(part.samples, full.samples):      # the readable first half, unchanged
        assert a.stamp_ns == b.stamp_ns and np.array_equal(a.plates_world, b.plates_world)


def test_cli_writes_every_report(tmp_path):
    path = _log(tmp_path, pert=Perturbations(seed=2))
    scene = tmp_path / 'scene.yaml'
    scene.write_text('cables: [{tension: 0.67, anchor: [-0.3, 0.0, 0.235]}]\n')
    out = tmp_path / 'report'
    res = subprocess.run([sys.executable, '-m', 'softarm_ros.replay.cli', str(path), '--arm',
                          'planar_30mm', '--scene', str(scene), '--out', str(out), '--quiet'],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert 'tip err [mm]' in res.stdout and 'real time' in res.stdout
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['synthetic'] and summary['samples'] > 50
    for name in ('samples.csv', 'centerlines.png', 'tip_error.png'):
        assert (out / name).stat().st_size > 100
    mcap = read_log(out / 'replay_mcap', ARM)
    assert '/softarm/plate_poses' in mcap.topics and '/softarm/tip' in mcap.topics
    meta = bagio.custom_metadata(out / 'replay_mcap')   # the log's metadata survives
    assert meta['synthetic'] is True and meta == {**bagio.custom_metadata(path),
                                                  'replay': meta['replay']}
    assert meta['replay']['arm'] == 'planar_30mm' and 'Cable' in meta['replay']['scene_loads']
    _check_tf(out / 'replay_mcap', ARM.n_plates)
    _check_foxglove(out / 'replay_mcap', summary['samples'])
    bad = subprocess.run([sys.executable, '-m', 'softarm_ros.replay.cli', str(tmp_path /
                          'nope'), '--arm', 'planar_30mm', '--quiet'], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and 'no such log' in bad.stderr


def _check_foxglove(path, n_samples):
    """The replay MCAP read back as Foxglove reads it: every topic the shipped layout
    (config/foxglove/softarm_replay.json) shows is there with its type; the markers' frame
    joins the layout's fixed frame through /tf and /tf_static; tip_pose carries a finite,
    positive definite covariance; /diagnostics has one status per sample."""
    from rosbags.highlevel import AnyReader
    layout = json.loads((ROOT / 'config' / 'foxglove' / 'softarm_replay.json').read_text())
    cfg = layout['configById']
    scene = cfg['3D!softarm']
    shown = set(scene['topics']) | {p['value'].split('.')[0] for p in
                                    cfg['Plot!tip_error']['paths']} | {
        cfg['DiagnosticSummary!softarm']['topicToRender']}
    want = {'/softarm/markers': 'visualization_msgs/msg/MarkerArray',
            '/softarm/plate_poses': 'geometry_msgs/msg/PoseArray',
            '/softarm/tip_pose': 'geometry_msgs/msg/PoseWithCovarianceStamped',
            '/softarm/tip_error': 'std_msgs/msg/Float64',
            '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
            '/tf_static': 'tf2_msgs/msg/TFMessage', '/tf': 'tf2_msgs/msg/TFMessage'}
    parents, first = {}, {}
    with AnyReader([path], default_typestore=bagio.TYPESTORE) as rd:
        types = {c.topic: c.msgtype for c in rd.connections}
        for conn, _t, raw in rd.messages():
            if conn.topic in ('/tf', '/tf_static'):
                for tf in rd.deserialize(raw, conn.msgtype).transforms:
                    parents[tf.child_frame_id] = tf.header.frame_id
            elif conn.topic not in first and conn.topic in want:
                first[conn.topic] = rd.deserialize(raw, conn.msgtype)
            if conn.topic == '/diagnostics':
                first['n_diag'] = first.get('n_diag', 0) + 1
    for topic, kind in want.items():
        assert types.get(topic) == kind, (topic, types.get(topic))
    mocap = {t for t in shown if t.startswith('/mocap/')}
    assert shown - mocap <= set(types), shown - set(types)
    assert len(mocap & set(types)) == ARM.n_plates       # every measured plate is shown
    frame = first['/softarm/markers'].markers[0].header.frame_id
    chain = [frame]
    while chain[-1] in parents and len(chain) < 10:
        chain.append(parents[chain[-1]])
    assert chain[-1] == scene['followTf'] == 'mocap', chain
    assert parents['softarm_plate_0'] == 'softarm_base'           # /tf_static
    cov = np.asarray(first['/softarm/tip_pose'].pose.covariance).reshape(6, 6)
    assert np.all(np.isfinite(cov)) and np.linalg.eigvalsh(0.5 * (cov + cov.T)).min() > 0
    assert first['n_diag'] == n_samples


def _check_tf(path, n_plates):
    """/tf of the output MCAP: mocap -> softarm_base (the logged base plate), then the
    node's plate and tip frames.  Composing mocap -> base -> softarm_tip gives the
    /softarm/tip point written beside it (float rounding: < 1e-12 m)."""
    from rosbags.highlevel import AnyReader
    from scipy.spatial.transform import Rotation
    tfs, tips, base_meas = {}, {}, {}
    with AnyReader([path], default_typestore=bagio.TYPESTORE) as rd:
        for conn, t, raw in rd.messages():
            if conn.topic == '/tf':
                tfs[t] = rd.deserialize(raw, conn.msgtype).transforms
            elif conn.topic == '/softarm/tip':
                p = rd.deserialize(raw, conn.msgtype).point
                tips[t] = np.array([p.x, p.y, p.z])
            elif conn.topic == '/mocap/plate_0/pose':
                p = rd.deserialize(raw, conn.msgtype).pose.position
                base_meas[t] = np.array([p.x, p.y, p.z])
    assert len(tfs) == len(tips) > 50
    names = [f'softarm_plate_{k}' for k in range(1, n_plates)] + ['softarm_tip']  # 0: static
    for t, frames in tfs.items():
        assert [(f.header.frame_id, f.child_frame_id) for f in frames] == [
            ('mocap', 'softarm_base')] + [('softarm_base', c) for c in names]
        (base, tip) = (frames[0].transform, frames[-1].transform)
        rot = Rotation.from_quat([base.rotation.x, base.rotation.y, base.rotation.z,
                                  base.rotation.w])
        p = rot.apply([tip.translation.x, tip.translation.y, tip.translation.z]) + [
            base.translation.x, base.translation.y, base.translation.z]
        np.testing.assert_allclose(p, tips[t], rtol=0, atol=1e-12)
        np.testing.assert_allclose([base.translation.x, base.translation.y,
                                    base.translation.z], base_meas[t], rtol=0, atol=1e-12)


@pytest.mark.ros
def test_player_node_monitor_chain(tmp_path):
    pytest.importorskip('rclpy')
    path = _log(tmp_path)         # unperturbed: the live chain must reproduce the truth
    scene = tmp_path / 'scene.yaml'
    scene.write_text('cables: [{tension: 0.67, anchor: [-0.3, 0.0, 0.235]}]\n')
    res = subprocess.run([sys.executable, '-m', 'softarm_ros.demo', '--bag', str(path),
                          '--arm', 'planar_30mm', '--scene', str(scene), '--rate', '2',
                          '--pressure-resolution', '0'],
                         cwd=ROOT, env=ros_env(71), capture_output=True, text=True,
                         timeout=180)
    assert res.returncode == 0, res.stdout + res.stderr
    assert 'summary' in res.stdout and 'tip error [mm]' in res.stdout
    mean = float(res.stdout.split('tip error [mm]')[1].split('mean')[1].split()[0])
    # Each estimate paired with the mocap frame of its own stamp, every input solved: the
    # live chain reproduces the unperturbed log's truth as the offline replay does (< 0.01
    # mm there); the margin covers inputs a slow cycle merges (newest per channel wins).
    assert mean < 0.05


def test_ctrl_c_while_the_player_publishes_exits_cleanly(tmp_path, monkeypatch):
    """Ctrl-C lands in a publish call: rclpy has shut the context down, and publish raises
    RCLError ('context is invalid'), which once came out as a traceback.  After shutdown
    any error of the playback is the interrupt: exit 0; before it, errors still propagate."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError

    from softarm_ros import player
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', '77')
    path = _log(tmp_path)

    def interrupted(*_a, **_k):          # what rclpy's SIGINT handler leaves behind
        rclpy.shutdown()
        raise RCLError("publisher's context is invalid")
    monkeypatch.setattr(player, 'play', interrupted)
    assert player.main([str(path)]) == 0

    def broken(*_a, **_k):
        raise RCLError('a real failure')
    monkeypatch.setattr(player, 'play', broken)
    with pytest.raises(RCLError):
        player.main([str(path)])


def test_replay_counts_multiple_equilibria_and_reports_them_apart(tmp_path):
    """20 mm arm pulled left by 0.67 N while the pressure rises: above ~45 kPa the followed
    branch and the cold answer differ (two equilibria), and the summary keeps them apart."""
    arm = sm.load_arm('planar_20mm')
    scene = sm.Loads(tip_force=(-0.67, 0.0, 0.0))
    proto = Protocol(('right',), (90e3,), trials=1, ramp_s=2.0, hold_s=0.3, rest_s=0.2)
    out = tmp_path / 'bistable'
    generate(arm, scene, proto, out, perturbations=NONE)
    log = read_log(out, arm, inputs=InputConfig(scene=scene))
    res = replay(log, arm)                          # check_branch on by default
    s = summarize(res, log)
    assert s['multiple_equilibria'] > 10 and s['failures'] == 0
    assert s['multiple_equilibria'] == int(res.multiple.sum())
    assert 'mean_error_mm_multiple' in s and 'mean_error_mm_unique' in s
    # The log's truth follows the same branch as the replay: no error on either set.
    assert s['tip_error_mm_multiple'] < 0.01 and s['tip_error_mm_unique'] < 0.01


def test_player_clock_and_restamp_on_a_real_graph(tmp_path):
    """softarm-play --clock publishes /clock with the log time (each message's log time
    before it, non-decreasing, within the log) and --restamp then stamps with that time;
    --restamp alone stamps with the wall clock."""
    import time

    from rosbags.highlevel import AnyReader
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import FluidPressure

    from rosgraph import Client
    path = _log(tmp_path)
    with AnyReader([path], default_typestore=bagio.TYPESTORE) as rd:
        conns = [c for c in rd.connections if c.topic == '/pressure/right']
        times = [t for _c, t, _raw in rd.messages(connections=conns)]
        played = [c for c in rd.connections if 'pressure' in c.topic or 'wrench' in c.topic]
        span = [t for _c, t, _raw in rd.messages(connections=played)]
        recorded = [rd.deserialize(raw, c.msgtype).header.stamp
                    for c, _t, raw in rd.messages(connections=conns)]
    recorded = {s.sec * 10 ** 9 + s.nanosec for s in recorded}

    def play(*flags):
        client = Client(80)
        try:
            client.listen(Clock, '/clock', qos=10000)
            client.listen(FluidPressure, '/pressure/right', qos=10000)     # --reliable
            wall0 = time.time_ns()
            player = subprocess.Popen([sys.executable, '-m', 'softarm_ros.player', str(path),
                                       *flags, '--rate', '4', '--reliable'], cwd=ROOT,
                                      env=ros_env(80), text=True, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT)
            end = time.monotonic() + 60
            while player.poll() is None and time.monotonic() < end:
                client.spin(0.05)
            client.spin(0.3)
            wall1 = time.time_ns()
            assert player.wait(5) == 0, player.communicate()[0]
        finally:
            client.close()
        return ([c.clock.sec * 10 ** 9 + c.clock.nanosec for c in client.got['/clock']],
                [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
                 for m in client.got['/pressure/right']], wall0, wall1)
    clocks, stamps, _w0, _w1 = play('--clock', '--restamp')
    assert len(clocks) > len(times) and clocks == sorted(clocks)
    assert span[0] <= clocks[0] and clocks[-1] == span[-1]   # within the log, to its end
    assert set(times) <= set(clocks)                # each message's log time went out
    assert stamps == times                          # now, on that clock: the log time
    clocks, stamps, wall0, wall1 = play('--restamp')
    assert not clocks and len(stamps) == len(times)
    assert all(wall0 <= s <= wall1 for s in stamps) and not set(stamps) & recorded


def test_fusing_the_tip_finds_a_hidden_load_and_scores_the_held_out_plates(tmp_path):
    """A log generated with a tip force the replay's scene does not have (a hidden load):
    ``--fuse tip`` estimates it from the measured tip, and the held-out plates' errors
    fall from the open-loop model's to the motion capture's noise."""
    from softarm_ros.replay import fuse as fz
    hidden = (-0.15, 0.0, 0.05)
    out = tmp_path / 'hidden'
    proto = Protocol(('right',), (60e3,), trials=1, ramp_s=1.5, hold_s=0.5, rest_s=0.2,
                     mocap_rate_hz=20.0)
    noise = Perturbations(0, 0, 2e-4, 0, 0, 0, 0, seed=4)
    generate(ARM, SCENE, proto, out, perturbations=noise, hidden=((0.0, hidden),))
    assert bagio.custom_metadata(out)['hidden_tip_force'] == [[0.0, list(hidden)]]
    log = read_log(out, ARM, inputs=InputConfig(scene=SCENE))
    res = replay(log, ARM)
    f = fz.fuse(log, ARM, res, fz.parse_plates('tip', ARM.n_plates), ('tip_force',),
                mocap_sigma_m=2e-4)
    s = fz.summarize_fused(f, ARM)
    assert s['held_out_plates'] == [1, 2, 3, 4, 5] and s['samples_fused'] == len(log.samples)
    # Open loop misses the hidden 0.16 N: plates mm off (measured 8.6 mm).  Fused, the
    # held-out error is the markers' own (0.2 mm per axis, twice the variance against the
    # base plate: mean distance ~0.5 mm) and the shape's from the estimate's spread
    # (measured 0.43 mm); the estimate within 4 sigma (measured (-0.155, 0.055) N, sigma
    # 0.01 N).
    assert s['held_out_error_open_loop_mm'] > 3.0
    assert s['held_out_error_fused_mm'] < 0.25 * s['held_out_error_open_loop_mm']
    end = s['estimate_at_end']
    for c, want in zip('xz', (hidden[0], hidden[2])):
        v = end[f'tip_force.{c}']
        assert abs(v['value'] - want) < 4 * v['sigma'] + 1e-3, (c, v, want)
    # The command line writes the estimates beside the report.
    from softarm_ros.replay import cli as replay_cli
    scene = tmp_path / 'scene.yaml'
    scene.write_text('cables: [{tension: 0.67, anchor: [-0.3, 0.0, 0.235]}]\n')
    rep = tmp_path / 'report'
    assert replay_cli.main([str(out), '--arm', 'planar_30mm', '--scene', str(scene),
                            '--out', str(rep), '--fuse', 'tip', '--no-mcap', '--quiet',
                            '--no-branch-check', '--mocap-sigma-mm', '0.2']) == 0
    summary = json.loads((rep / 'summary.json').read_text())
    assert summary['fusion']['held_out_error_fused_mm'] == pytest.approx(
        s['held_out_error_fused_mm'], rel=0.2)
    # Scored against the hidden schedule the log's metadata keeps: a few sigma (0.01 N at
    # the end) on average, the first samples' convergence from the prior included
    # (measured 0.031 N).
    assert summary['fusion']['hidden_tip_force_rms_error_n'] < 0.06
    assert summary['fusion']['hidden_tip_force_at_end_n'] == list(hidden)
    assert (rep / 'estimates.csv').read_text().startswith('t_s,tip_force.x')
    assert (rep / 'fusion.png').stat().st_size > 1000
    with pytest.raises(sm.ConfigError, match="takes 'tip', 'plate_<k>' and 'imu_<k>'"):
        fz.parse_plates('tip,elbow', ARM.n_plates)
    with pytest.raises(sm.ConfigError, match='plate 0 out of range'):
        fz.parse_plates('plate_0', ARM.n_plates)


def test_the_generator_records_an_imu_reading_the_support_force(tmp_path):
    """``imu=Imu(plate, noise, bias)``: /imu/plate_<k> holds -R^T g + bias (noise 0 here),
    R the true plate's rotation, which a solve of the same inputs gives."""
    from softarm_ros.synthetic import Imu
    arm = sm.load_arm('spatial_40mm')
    scene = sm.Loads(gravity=(0.0, 0.0, -9.81))
    proto = Protocol(('a1',), (50e3,), trials=1, ramp_s=0.5, hold_s=0.2, rest_s=0.1,
                     mocap_rate_hz=10.0)
    out = tmp_path / 'imu'
    bias = (0.01, -0.02, 0.03)
    generate(arm, scene, proto, out, perturbations=NONE, imu=Imu(3, 0.0, bias))
    with bagio.open_reader(out) as r:
        conns = [c for c in r.connections if c.topic == '/imu/plate_3']
        assert conns and conns[0].msgtype == 'sensor_msgs/msg/Imu'
        msgs = [(t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages(conns)]
        pres = {}
        for c, t, raw in r.messages([c for c in r.connections
                                     if c.topic.startswith('/pressure/')]):
            pres.setdefault(t, {})[c.topic.split('/')[-1]] = r.deserialize(
                raw, c.msgtype).fluid_pressure
    assert len(msgs) > 5
    t, m = msgs[len(msgs) // 2]
    # The recorded pressures are the true ones here (no perturbations, no lag).
    st = sm.solve(arm, pres[t], scene)
    rot = st.rotations[st.plate_index[3]]
    want = -(rot.T @ np.array(scene.gravity)) + np.array(bias)
    a = m.linear_acceleration
    np.testing.assert_allclose((a.x, a.y, a.z), want, atol=1e-6)
    assert m.orientation_covariance[0] == -1.0


def test_fusing_an_imu_from_the_log_finds_the_hidden_load_it_can_see(tmp_path):
    """``--fuse imu_3``: the log's /imu/plate_3 (an IMU at rest on plate 3, noise-free)
    read beside each sample and fused as the node fuses it (``fusion.imu_gravity``); with
    no plate fused, every plate but the base is held out.  A hidden tip force moves every
    plate; the IMU sees two of its three directions (its turn about gravity is
    invisible), enough to pull the held-out shape toward the truth."""
    from softarm_ros.replay import fuse as fz
    from softarm_ros.synthetic import Imu
    arm = sm.load_arm('spatial_40mm')
    scene = sm.Loads(gravity=(0.0, 0.0, -9.81))
    proto = Protocol(('a1',), (50e3,), trials=1, ramp_s=1.0, hold_s=0.5, rest_s=0.2,
                     mocap_rate_hz=10.0)
    out = tmp_path / 'imu_hidden'
    generate(arm, scene, proto, out, perturbations=NONE, imu=Imu(3, 0.0, (0.0, 0.0, 0.0)),
             hidden=((0.0, (0.1, 0.05, 0.0)),))
    log = read_log(out, arm, inputs=InputConfig(scene=scene))
    assert all(3 in s.imu for s in log.samples[1:])
    res = replay(log, arm)
    assert fz.parse_fuse('imu_3', arm.n_plates) == ((), (3,))
    assert fz.parse_fuse('tip,imu_3', arm.n_plates) == ((arm.n_plates - 1,), (3,))
    with pytest.raises(sm.ConfigError, match="an IMU is 'imu_<k>'"):
        fz.parse_fuse('imu_99', arm.n_plates)
    f = fz.fuse(log, arm, res, (), ('tip_force',), imus=(3,), imu_sigma=0.002)
    s = fz.summarize_fused(f, arm)
    assert s['fused_imus'] == [3] and s['held_out_plates'] == list(range(1, arm.n_plates))
    assert s['samples_fused'] >= len(log.samples) - 2
    # Open loop misses the hidden 0.11 N by millimetres (measured 7.6 mm); fused, the
    # noise-free IMU pulls the shape to the truth (measured 0.005 mm; the unseen
    # direction, about gravity, stays at the prior mean, here the truth's 0).
    assert s['held_out_error_open_loop_mm'] > 2.0
    assert s['held_out_error_fused_mm'] < 0.05 * s['held_out_error_open_loop_mm']
    end = s['estimate_at_end']
    for c, want in zip('xy', (0.1, 0.05)):
        v = end[f'tip_force.{c}']
        assert abs(v['value'] - want) < 4 * v['sigma'], (c, v, want)   # measured 1e-4 N
