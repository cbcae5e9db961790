# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""One input path (issue 11): the replay reads messages through the node's own input stage
and parameter file, and a log replayed offline gives the states the node computed live."""
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

import softarm_model as sm
from conftest import ROOT, ros_env
from softarm_ros import bagio
from softarm_ros.inputs import InputConfig, defaults, load_params
from softarm_ros.replay import read_log, replay
from softarm_ros.synthetic import Perturbations, Protocol, generate

ARM = sm.load_arm('planar_30mm')
CABLE = sm.Cable(0.67, (-0.3, 0.0, 0.235))
SHORT = Protocol(('right',), (80e3,), trials=1, ramp_s=1.0, hold_s=0.3, rest_s=0.2)
NOISY = Perturbations(lag_inflate_s=0, lag_deflate_s=0, channel_gain_sigma=0,
                      actuator_jitter_m=0)


@pytest.fixture(scope='module')
def log(tmp_path_factory):
    out = tmp_path_factory.mktemp('logs') / 'clean'
    generate(ARM, sm.Loads(cables=(CABLE,)), SHORT, out, perturbations=NOISY,
             tip_wrench=((0.0, 0.0, -0.05), (0.0, 0.0, 0.0)))
    return out


@pytest.fixture(scope='module')
def live_log(log, tmp_path_factory):
    """The log behind a 0.6 s lead-in: the first wrench (6 copies at 10 Hz), then 50
    cycles of the first pressures (new stamps, no motion capture: no replay sample).  Played live,
    start-up effects land in the lead-in, where they change nothing: DDS orders messages
    per topic, not across topics (the first wrench reached the node after a few pressure
    cycles once: 21 um at the 7th sample), and a node still starting drops readings from
    its 5-deep sensor queue (a cycle assembled from two readings: 0.9 mm at the first)."""
    import dataclasses as dc
    out = tmp_path_factory.mktemp('logs') / 'lead_in'
    with AnyReader([log], default_typestore=bagio.TYPESTORE) as rd, \
            bagio.BagWriter(out) as w:
        msgs = [(c.topic, t, rd.deserialize(raw, c.msgtype)) for c, t, raw in rd.messages()]
        t0 = msgs[0][1]
        first = {}
        for topic, _t, m in msgs:
            first.setdefault(topic, m)
        for k in range(6):                 # best effort: one copy could be dropped
            w.write('/tip_wrench', t0 - 600_000_000 + k * 100_000_000, first['/tip_wrench'])
        for k in range(50):
            t = t0 - 500_000_000 + k * 10_000_000
            stamp = bagio.TYPESTORE.types['builtin_interfaces/msg/Time'](
                sec=t // 10 ** 9, nanosec=t % 10 ** 9)
            for topic in sorted(first):
                if topic.startswith('/pressure/'):
                    m = first[topic]
                    w.write(topic, t, dc.replace(m, header=dc.replace(m.header, stamp=stamp)))
        for topic, t, m in msgs:
            w.write(topic, t, m)
    return out


def _params(tmp_path, **values):
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': values}}))
    return path


def _rewrite(src, dst, edit):
    """Copy ``src`` to ``dst`` with ``edit(topic, msg, k) -> msg or None`` (None: drop)."""
    counts = {}
    with AnyReader([src], default_typestore=bagio.TYPESTORE) as rd, bagio.BagWriter(dst) as w:
        for conn, t, raw in rd.messages():
            k = counts[conn.topic] = counts.get(conn.topic, -1) + 1
            msg = edit(conn.topic, rd.deserialize(raw, conn.msgtype), k)
            if msg is not None:
                w.write(conn.topic, t, msg)
    return dst


# ----------------------------------------------------------------- the parameter file

def test_the_shipped_parameter_file_holds_the_defaults():
    assert load_params(ROOT / 'config' / 'softarm_estimator.yaml') == defaults()


def test_parameter_file_errors_name_the_file_and_key(tmp_path):
    with pytest.raises(sm.ConfigError, match=r"params.yaml.*ros__parameters.stepz.*allowed"):
        load_params(_params(tmp_path, stepz=3))
    with pytest.raises(sm.ConfigError, match=r"params.yaml.*pressure_reference.*allowed"):
        load_params(_params(tmp_path, pressure_reference='relative'))
    with pytest.raises(sm.ConfigError, match=r"params.yaml.*steps.*expects an integer"):
        load_params(_params(tmp_path, steps=2.5))
    other = tmp_path / 'other.yaml'
    other.write_text('some_node: {ros__parameters: {steps: 3}}\n')
    with pytest.raises(sm.ConfigError, match=r'other.yaml.*no block for node'):
        load_params(other)


def test_blocks_apply_in_file_order_as_params_file_does(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**: {ros__parameters: {steps: 12, channel_timeout: 0.5}}\n'
                    '/arm1/softarm_estimator: {ros__parameters: {steps: 30}}\n'
                    'other_node: {ros__parameters: {steps: 99}}\n')
    v = load_params(path)
    assert v['steps'] == 30 and v['channel_timeout'] == 0.5 and v['max_rate_hz'] == 500.0


# ----------------------------------------------------------------- the node's rules in the replay

def test_scale_and_absolute_reference_apply_in_the_replay(log, tmp_path):
    """The same log recorded as absolute kPa replays to the same gauge pressures [Pa]
    (rounding of the float arithmetic only: < 1e-9 relative)."""
    def to_abs_kpa(topic, msg, k):
        if topic.startswith('/pressure/'):
            msg.fluid_pressure = (msg.fluid_pressure + 101325.0) / 1e3
        return msg
    kpa = _rewrite(log, tmp_path / 'kpa', to_abs_kpa)
    cfg = InputConfig.from_file(_params(tmp_path, pressure_scale=1000.0,
                                        pressure_reference='absolute'))
    a = read_log(log, ARM)
    b = read_log(kpa, ARM, inputs=cfg)
    pa, pb = (np.array([s.pressures for s in x.samples]) for x in (a, b))
    assert pa.shape == pb.shape and pa.shape[0] > 50
    np.testing.assert_allclose(pb, pa, rtol=0, atol=1e-9 * 101325.0)
    # Read as gauge Pa, the same kPa log is ~100 Pa: nothing near the recorded 80 kPa.
    assert max(s.pressures.max() for s in read_log(kpa, ARM).samples) < 300.0


def test_loads_come_from_the_parameter_file(log, tmp_path):
    cfg = InputConfig.from_file(_params(tmp_path, cable_tension=0.67,
                                        cable_anchor=[-0.3, 0.0, 0.235]))
    s = read_log(log, ARM, inputs=cfg).samples[-1]
    assert s.loads.cables == (CABLE,)
    np.testing.assert_allclose(s.loads.tip_force, (0.0, 0.0, -0.05))    # + the logged wrench


def test_a_wrench_in_an_unknown_frame_is_rejected_not_taken_as_base(log, tmp_path):
    def camera_frame(topic, msg, k):
        if topic == '/tip_wrench':
            msg.header.frame_id = 'camera'
        return msg
    data = read_log(_rewrite(log, tmp_path / 'cam', camera_frame), ARM)
    assert data.bad_wrenches > 10
    assert all(s.loads.tip_force == (0.0, 0.0, 0.0) for s in data.samples)


def test_a_silent_channel_in_a_log_is_a_fault_as_on_the_node(log, tmp_path):
    """'left' stops for 0.5 s (> channel_timeout 0.1 s): no sample pairs with the frames of
    that gap; the default timeout comes from the parameters."""
    def gap(topic, msg, k):
        return None if topic == '/pressure/left' and 100 <= k < 150 else msg
    full, cut = read_log(log, ARM), read_log(_rewrite(log, tmp_path / 'gap', gap), ARM)
    assert full.channel_faults == 0 and cut.channel_faults >= 1
    # ~0.4 s of 50 Hz frames (0.1 s of the gap is within the timeout) become unaligned.
    assert 15 <= len(full.samples) - len(cut.samples) <= 26
    longer = read_log(_rewrite(log, tmp_path / 'gap2', gap), ARM,
                      inputs=InputConfig.from_values({'channel_timeout': 1.0}))
    assert longer.channel_faults == 0


# ----------------------------------------------------------------- node vs replay

@pytest.mark.parametrize('calibrated', [False, True], ids=['bundled_arm', 'calibrated_arm'])
def test_the_node_live_and_the_replay_offline_give_the_same_states(live_log, tmp_path,
                                                                   calibrated):
    """The log is played into a real node (softarm-play, recorded timing and stamps) and
    replayed offline with the node's parameter file.  Each estimate the node published is
    paired with the replay's sample of the same input cycle (the readings' own stamps, per
    channel: the node's ~/status names them), and every pair must agree.  Both solve to the
    residual tolerance 1e-8 N from different warm starts; the tip compliance of this arm is
    below 1 m/N, so the two differ by < 1e-8 m; the bound is 1e-7 m.  With a calibrated
    arm file (offset, gain and lag filter per channel) the node's input stage applies the
    same calibration as the replay's."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PointStamped

    from rosgraph import graph
    arm, extra = ARM, {}
    if calibrated:
        data = yaml.safe_load(open(sm.bundled_arm_path('planar_30mm')))
        data['calibration'] = {'channels': {'right': {'offset_pa': -800.0, 'gain': 1.04,
                                                      'lag_rise_s': 0.2, 'lag_fall_s': 0.5}}}
        path = tmp_path / 'calibrated.yaml'
        path.write_text(yaml.safe_dump(data))
        arm, extra = sm.load_arm(path), {'arm_config': str(path)}
    # load_timeout 0: the (constant) wrench never goes stale, so a starved node's late
    # wrench callback cannot change the loads of a sample (the timeout has its own tests).
    # Reliable pressures (player --reliable, node subscriptions overridden to match): a
    # busy machine must not drop readings, or the node would assemble a cycle from other
    # messages than the replay (measured: 21 um apart at one sample).
    reliable = {c: {'subscription': {'reliability': 'reliable', 'depth': 1000}}
                for c in ('/pressure/left', '/pressure/right')}
    # channel_timeout 5 s: a starved callback thread must not declare a channel silent
    # (receive time on the node, log time in the replay; the faults have their own tests).
    params = _params(tmp_path, cable_tension=0.67, cable_anchor=[-0.3, 0.0, 0.235],
                     pressure_resolution=0.0, load_timeout=0.0, channel_timeout=5.0,
                     qos_overrides=reliable, **extra)
    domain = 74 if calibrated else 71
    with graph(domain, {}, ros_args=('--params-file', str(params))) as (node, client):
        client.listen(PointStamped, 'tip')
        client.listen(DiagnosticStatus, '/softarm_estimator/status')
        assert client.wait_for(lambda: client.node.count_publishers('tip') > 0, 60)
        player = subprocess.Popen([sys.executable, '-m', 'softarm_ros.player', str(live_log),
                                   '--reliable'],
                                  cwd=ROOT, env=ros_env(domain), text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        end = time.monotonic() + 60
        while player.poll() is None and time.monotonic() < end:
            client.spin(0.1)
        client.spin(1.0)
        out = player.communicate(timeout=5)[0]
        assert player.returncode == 0, out
    # The node publishes a cycle's status, then its estimate (one thread, reliable QoS):
    # the k-th 'solved' status is the k-th tip, and their stamps say so.
    solved = [{kv.key: kv.value for kv in m.values} for m in
              client.got['/softarm_estimator/status'] if m.message.startswith('solved')]
    tips = client.got['tip']
    assert len(solved) == len(tips) > 50, (len(solved), len(tips))
    live = {}
    for st, m in zip(solved, tips):
        assert int(st['stamp_ns']) == m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec
        live[st['input_stamps_ns']] = (m.point.x, m.point.y, m.point.z)
    data = read_log(live_log, arm, inputs=InputConfig.from_file(params))
    res = replay(data, arm, covariance=False)
    offline = {','.join(map(str, s.sample.input_stamps)): tip
               for s, tip in zip(data.samples, res.model[:, -1])}
    common = sorted(set(live) & set(offline))
    # Cycles the live node assembled from other readings than the log order gives (DDS
    # keeps order per topic, not across the channel topics: on a loaded machine a delayed
    # reading of one channel makes a cycle of two sensor cycles; measured 0 to 28 of 125)
    # are other inputs, with no offline pair.  Every pair is held to 1e-7 m; a unit,
    # frame or calibration error moves all of them.
    assert len(common) >= 0.5 * len(offline) and len(offline) > 50, (len(common), len(live))
    d = np.array([np.linalg.norm(np.subtract(live[k], offline[k])) for k in common])
    assert d.max() < 1e-7, (d.max(), int(np.argmax(d)), len(d))
    # And the loads (and the calibration) mattered: without them the tips differ by cm.
    bare = replay(read_log(live_log, ARM), ARM, covariance=False)
    assert np.nanmax(np.linalg.norm(bare.model[:, -1] - res.model[:, -1], axis=1)) > 0.01
    if calibrated:
        plain = replay(read_log(live_log, ARM, inputs=InputConfig.from_file(params)), ARM,
                       covariance=False)
        assert np.nanmax(np.linalg.norm(plain.model[:, -1] - res.model[:, -1], axis=1)) > 1e-3


def test_replay_cli_takes_the_node_parameter_file(log, tmp_path):
    """--params alone names the arm and the loads; --scene replaces the loads; a replay
    without --arm or --params is a one-line error."""
    import json
    params = _params(tmp_path, arm_config='planar_30mm', cable_tension=0.67,
                     cable_anchor=[-0.3, 0.0, 0.235])
    flags = ['--quiet', '--no-plots', '--no-mcap', '--no-branch-check']

    def run(*args):
        return subprocess.run([sys.executable, '-m', 'softarm_ros.replay.cli', str(log),
                               *map(str, args), *flags], cwd=ROOT, capture_output=True,
                              text=True, timeout=300)
    res = run('--params', params, '--out', tmp_path / 'a')
    assert res.returncode == 0, res.stderr
    a = json.loads((tmp_path / 'a' / 'summary.json').read_text())
    assert a['arm'] == 'planar_30mm' and a['tip_error_mm'] < 1.0      # noise only
    scene = tmp_path / 'none.yaml'
    scene.write_text('gravity: [0, 0, 0]\n')
    res = run('--params', params, '--scene', scene, '--out', tmp_path / 'b')
    b = json.loads((tmp_path / 'b' / 'summary.json').read_text())
    assert b['tip_error_mm'] > 10 * a['tip_error_mm']                   # the cable is gone
    res = run('--out', tmp_path / 'c')
    assert res.returncode == 2 and 'give --arm ARM, or --params' in res.stderr
