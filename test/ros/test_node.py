# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""softarm_estimator on a real ROS graph: the node runs as its console script in a separate
process and a client (its own Context) drives it, as a user would."""
import math

import numpy as np
import pytest

import softarm_model as sm

rclpy = pytest.importorskip('rclpy')
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, PoseArray, PoseStamped, WrenchStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from sensor_msgs.msg import FluidPressure  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from conftest import ROOT as ROOT_DIR  # noqa: E402
from rosgraph import Client, NodeProcess, graph  # noqa: E402

pytestmark = pytest.mark.ros
ARM = sm.load_arm('planar_30mm')
EXACT = 1e-9   # m: published poses equal softarm_model.solve on the same inputs


def _diag(client):
    msgs = client.got['/diagnostics']
    if not msgs:
        return {}
    return {kv.key: kv.value for kv in msgs[-1].status[0].values} | {
        '_level': msgs[-1].status[0].level, '_message': msgs[-1].status[0].message}


def _plates(msg):
    return np.array([[p.position.x, p.position.y, p.position.z] for p in msg.poses])


def _wrench(frame, force):
    w = WrenchStamped()
    w.header.frame_id = frame
    w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = force
    return w


def _wrench_out(client, wpub, frame, force, times=5):
    """Publish a wrench a few times over ~0.3 s: the node reads tip_wrench best effort
    (sensor-data QoS), so a single message sent before its reader has matched this writer
    can be lost, as with a real F/T sensor."""
    for _ in range(times):
        wpub.publish(_wrench(frame, force))
        client.spin(0.06)


@pytest.fixture(scope='module')
def array_node():
    domain = 61
    node = NodeProcess(domain, {'input_mode': 'array', 'diagnostics_period': 0.2})
    client = Client(domain)
    for topic, kind in (('tip', PointStamped), ('plate_poses', PoseArray),
                        ('/diagnostics', DiagnosticArray)):
        client.listen(kind, topic)
    pub = client.publisher(Float64MultiArray, 'pressures')
    wpub = client.publisher(WrenchStamped, 'tip_wrench')
    assert client.wait_matched(pub, 30) and client.wait_matched(wpub, 30), node.stop()[2]
    yield node, client, pub, wpub
    client.close()
    node.stop()


def _send(client, pub, values, expect_new=True, timeout=10.0):
    n0 = len(client.got['tip'])
    pub.publish(Float64MultiArray(data=[float(v) for v in values]))
    if expect_new:
        assert client.wait_for(lambda: len(client.got['tip']) > n0, timeout), values
        client.wait_for(lambda: len(client.got['plate_poses']) >= len(client.got['tip']), 2)
        return client.got['tip'][-1], client.got['plate_poses'][-1]
    client.spin(0.5)
    assert len(client.got['tip']) == n0, f'published for bad input {values}'
    return None, None


def test_array_input_matches_the_model_with_base_frame_wrench(array_node):
    node, client, pub, wpub = array_node
    _wrench_out(client, wpub, 'softarm_base', (-0.67, 0.0, 0.0))
    loads = sm.Loads(tip_force=(-0.67, 0, 0))
    tip, poses = _send(client, pub, [0.0, 80e3])
    first = sm.solve(ARM, [0.0, 80e3], loads)                 # the node's first solve is cold
    assert np.linalg.norm(_plates(poses) - first.plate_positions, axis=1).max() < EXACT
    assert tip.header.frame_id == 'softarm_base' == poses.header.frame_id
    tip, poses = _send(client, pub, [0.0, 60e3])
    second = sm.solve(ARM, [0.0, 60e3], loads, start=first)   # then warm-started
    got = np.array([tip.point.x, tip.point.y, tip.point.z])
    assert np.linalg.norm(got - second.tip_position) < EXACT
    quat = np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                     for p in poses.poses])
    assert np.allclose(quat, second.plate_poses[:, 3:], atol=1e-9)
    _wrench_out(client, wpub, 'softarm_base', (0.0, 0.0, 0.0))


def test_bad_inputs_are_skipped_and_reported(array_node):
    node, client, pub, wpub = array_node
    _send(client, pub, [0.0, 30e3])
    before = dict(_diag(client))
    for bad in ([math.nan, 1e3], [math.inf, 0.0], [1e3], [0.0, 1e3, 2e3], [-5e3, 0.0],
                [0.0, 150e3]):
        _send(client, pub, bad, expect_new=False)
    _wrench_out(client, wpub, 'world', (1.0, 0.0, 0.0))          # unknown frame
    _wrench_out(client, wpub, 'softarm_base', (-40.0, 0.0, 0.0))  # beyond the arm's capacity
    _send(client, pub, [0.0, 90e3], expect_new=False, timeout=5)
    assert node.alive()
    assert client.wait_for(lambda: int(_diag(client).get('convergence_failures', 0)) >= 1, 5)
    d = _diag(client)
    assert int(d['bad_inputs']) - int(before.get('bad_inputs', 0)) >= 7
    # the conversion applied and the calibration in use are named (the bundled arm has none)
    assert d['pressure_conversion'] == 'gauge [Pa] = 1 x reading - 0 Pa (gauge input)'
    assert d['calibration'] == 'none'
    _wrench_out(client, wpub, 'softarm_base', (0.0, 0.0, 0.0))
    tip, _ = _send(client, pub, [0.0, 45e3])                   # still serving
    assert all(math.isfinite(v) for v in (tip.point.x, tip.point.y, tip.point.z))
    levels = {m.status[0].level for m in client.got['/diagnostics']}
    assert b'\x02' in levels                                    # ERROR was reported
    assert all(np.all(np.isfinite(_plates(m))) for m in client.got['plate_poses'])


def test_backbone_and_markers_only_while_subscribed(array_node):
    node, client, pub, _w = array_node
    _send(client, pub, [0.0, 20e3])
    client.spin(0.5)
    assert _diag(client)['backbones_computed'] == '0'
    assert _diag(client)['markers_computed'] == '0'
    client.listen(Path, 'backbone')
    client.listen(MarkerArray, 'markers')
    client.spin(1.0)
    _send(client, pub, [0.0, 25e3])
    assert client.wait_for(lambda: client.got['backbone'] and client.got['markers'], 5)
    assert len(client.got['backbone'][-1].poses) == 19
    assert client.wait_for(lambda: int(_diag(client)['backbones_computed']) >= 1, 3)
    assert int(_diag(client)['markers_computed']) >= 1
    client.unlisten('backbone')
    client.unlisten('markers')


def test_per_channel_input_with_follower_wrench_and_stamps():
    domain = 62
    node = NodeProcess(domain, {'input_mode': 'per_channel'})
    client = Client(domain)
    try:
        client.listen(PointStamped, 'tip')
        client.listen(PoseArray, 'plate_poses')
        pubs = {c: client.publisher(FluidPressure, f'pressure/{c}') for c in ARM.channels}
        wpub = client.publisher(WrenchStamped, 'tip_wrench')
        assert all(client.wait_matched(p, 30) for p in pubs.values()), node.stop()[2]
        assert client.wait_matched(wpub, 10)
        _wrench_out(client, wpub, 'softarm_tip', (-0.3, 0.0, 0.0))
        for ch, value, sec in (('left', 0.0, 5), ('right', 70e3, 7)):
            msg = FluidPressure(fluid_pressure=value)
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, 123
            pubs[ch].publish(msg)
            client.spin(0.2)
        assert client.wait_for(lambda: client.got['tip'], 10)
        tip = client.got['tip'][-1]
        # The estimate carries the oldest input stamp of its cycle (left at 5 s, right at 7 s).
        assert (tip.header.stamp.sec, tip.header.stamp.nanosec) == (5, 123)
        ref = sm.solve(ARM, [0.0, 70e3], sm.Loads(tip_force_local=(-0.3, 0, 0)))
        got = np.array([tip.point.x, tip.point.y, tip.point.z])
        assert np.linalg.norm(got - ref.tip_position) < EXACT
        assert np.linalg.norm(_plates(client.got['plate_poses'][-1]) - ref.plate_positions,
                              axis=1).max() < EXACT
    finally:
        client.close()
        rc, dt, out = node.stop()
    assert rc == 0 and dt < 2.0, (rc, dt, out)       # SIGINT: clean exit within 2 s


def test_broken_arm_file_fails_fast_naming_file_and_key(tmp_path):
    bad = tmp_path / 'bad_arm.yaml'
    bad.write_text('name: x\nsegments:\n  - length: -1\n    pair: {width: 0.03}\n')
    node = NodeProcess(63, {'arm_config': str(bad)})
    rc = node.proc.wait(timeout=60)
    out = node.proc.stdout.read()
    assert rc == 2
    assert 'bad_arm.yaml' in out and 'segments[0].length' in out


def test_invalid_parameter_fails_fast():
    node = NodeProcess(64, {'input_mode': 'telepathy'})
    rc = node.proc.wait(timeout=60)
    out = node.proc.stdout.read()
    assert rc == 2 and "allowed: ['per_channel', 'array']" in out


@pytest.mark.parametrize('param', [{'tolerance': 0.5}, {'steps': 0}, {'tolerance': 1e-3}])
def test_out_of_range_parameters_at_start_up_fail_in_one_line(param):
    """rclpy refuses an override outside the declared range with a 20-line traceback and
    exit 1; the node says it in one line and exits 2.  1e-3 N is inside the old range
    (1e-2) and outside sm.TOL_RANGE, which every solve enforces."""
    node = NodeProcess(74, param)
    rc = node.proc.wait(timeout=60)
    out = node.proc.stdout.read()
    lines = [x for x in out.splitlines() if 'configuration error' in x]
    assert rc == 2 and len(lines) == 1 and 'Traceback' not in out, out
    assert next(iter(param)) in lines[0]


def test_runtime_parameters_are_checked_by_the_callback(array_node):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    _node, client, _pub, _w = array_node
    params = AsyncParameterClient(client.node, 'softarm_estimator')
    assert params.wait_for_services(timeout_sec=10.0)

    def set_(name, value):
        fut = params.set_parameters([Parameter(name, value=value)])
        assert client.wait_for(fut.done, 10)
        return fut.result().results[0]
    bad = set_('max_rate_hz', -5.0)                      # the descriptor's range
    assert not bad.successful and 'out' in bad.reason
    zero = set_('friction_direction', [0.0, 0.0, 0.0])   # the node's own callback
    assert not zero.successful and 'non-zero' in zero.reason
    ro = set_('input_mode', 'per_channel')
    assert not ro.successful and ('read-only' in ro.reason or 'read only' in ro.reason)
    assert set_('tolerance', 1e-7).successful
    assert set_('tolerance', 1e-8).successful


def test_float32_kpa_input_and_a_qos_override():
    """array_type float32 and pressure_scale 1000 (a kPa sensor), with the pressures
    subscription overridden to RELIABLE by parameter: a best-effort publisher then cannot
    connect, a reliable one can, and the answer is the model's on the same inputs in Pa."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float32MultiArray
    domain = 64
    with graph(domain, {
        'input_mode': 'array', 'array_type': 'float32', 'pressure_scale': 1000.0,
        'qos_overrides./pressures.subscription.reliability': 'reliable'}) as (node, client):
        client.listen(PointStamped, 'tip')
        best = client.publisher(Float32MultiArray, 'pressures', QoSProfile(
            depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
        reliable = client.publisher(Float32MultiArray, 'pressures', QoSProfile(
            depth=5, reliability=ReliabilityPolicy.RELIABLE))
        assert client.wait_matched(reliable, 30), node.stop()[2]
        assert best.get_subscription_count() == 0          # the override took effect
        reliable.publish(Float32MultiArray(data=[0.0, 70.0]))      # kPa
        assert client.wait_for(lambda: client.got['tip'], 10)
        tip = client.got['tip'][-1].point
        ref = sm.solve(ARM, [0.0, 70e3]).tip_position
        assert np.linalg.norm([tip.x - ref[0], tip.y - ref[1], tip.z - ref[2]]) < EXACT


def test_the_parameter_file_applies_to_a_namespaced_node(tmp_path):
    """The shipped file is keyed /**: a node in /arm1 takes its values (here the spatial arm
    with array input), and every topic moves into the namespace."""
    text = (ROOT_DIR / 'config' / 'softarm_estimator.yaml').read_text()
    text = text.replace('arm_config: planar_30mm', 'arm_config: spatial_40mm').replace(
        'input_mode: per_channel', 'input_mode: array')
    params = tmp_path / 'params.yaml'
    params.write_text(text)
    domain = 65
    with graph(domain, {}, ros_args=('--params-file', str(params), '-r', '__ns:=/arm1')) \
            as (node, client):
        client.listen(PointStamped, '/arm1/tip')
        pub = client.publisher(Float64MultiArray, '/arm1/pressures')
        assert client.wait_matched(pub, 30), node.stop()[2]
        msg = Float64MultiArray(data=[60e3, 0.0, 0.0, 0.0, 0.0, 0.0])
        # Best-effort input: repeat until the node's reader has matched this writer too.
        assert client.wait_for(lambda: client.got['/arm1/tip'], 10,
                               poke=lambda: pub.publish(msg)), node.stop()[2]
        tip = client.got['/arm1/tip'][-1].point
        ref = sm.solve(sm.load_arm('spatial_40mm'), [60e3, 0, 0, 0, 0, 0]).tip_position
        assert np.linalg.norm([tip.x - ref[0], tip.y - ref[1], tip.z - ref[2]]) < EXACT
        # The frames follow the namespace: outputs in arm1/base, a wrench stamped in
        # arm1/tip is a follower load (softarm_tip, another arm's default, is refused).
        assert client.got['/arm1/tip'][-1].header.frame_id == 'arm1/base'
        wpub = client.publisher(WrenchStamped, '/arm1/tip_wrench')
        assert client.wait_matched(wpub, 10)
        spatial = sm.load_arm('spatial_40mm')

        def reaches(p, loads):
            ref = sm.solve(spatial, [p, 0, 0, 0, 0, 0], loads).tip_position
            msg = Float64MultiArray(data=[p, 0.0, 0.0, 0.0, 0.0, 0.0])

            def at_ref():
                q = client.got['/arm1/tip'][-1].point
                return np.linalg.norm([q.x - ref[0], q.y - ref[1], q.z - ref[2]]) < EXACT
            return client.wait_for(at_ref, 10, poke=lambda: pub.publish(msg))
        _wrench_out(client, wpub, 'softarm_tip', (0.0, -0.5, 0.0))
        assert reaches(61e3, sm.Loads())
        _wrench_out(client, wpub, 'arm1/tip', (-0.2, 0.0, 0.0))
        assert reaches(62e3, sm.Loads(tip_force_local=(-0.2, 0.0, 0.0)))



def test_integer_values_for_float_parameters_and_qualified_diagnostics():
    """-p max_rate_hz:=100 (an int) is taken as 100.0; a string is a one-line configuration
    error; diagnostics name the node by its fully qualified name."""
    domain = 67
    params = {'input_mode': 'array', 'max_rate_hz': 100, 'diagnostics_period': 0.2}
    with graph(domain, params, ros_args=('-r', '__ns:=/arm2')) as (node, client):
        client.listen(DiagnosticArray, '/diagnostics')
        assert client.wait_for(lambda: client.got['/diagnostics'], 30), node.stop()[2]
        st = client.got['/diagnostics'][-1].status[0]
        assert st.name == '/arm2/softarm_estimator: solver'
        assert st.hardware_id == '/arm2/softarm_estimator (planar_30mm)'
    bad = NodeProcess(domain, {'max_rate_hz': 'fast'})
    code = bad.proc.wait(timeout=60)
    out = bad.proc.stdout.read()
    assert code == 2 and 'Traceback' not in out and 'max_rate_hz' in out, out


def test_status_per_cycle_and_a_dead_channel_on_a_real_graph():
    """~/status says solved or why not; a channel that stops is an ERROR naming it, and
    nothing is published meanwhile (per-channel input)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    domain = 68
    with graph(domain, {'diagnostics_period': 0.1, 'channel_timeout': 0.1}) as (node, client):
        client.listen(DiagnosticStatus, '/softarm_estimator/status')
        client.listen(PointStamped, 'tip')
        client.listen(DiagnosticArray, '/diagnostics')
        pubs = {c: client.publisher(FluidPressure, f'pressure/{c}') for c in ARM.channels}
        assert all(client.wait_matched(p, 30) for p in pubs.values()), node.stop()[2]

        def cycle(channels, value):
            for ch in channels:
                m = FluidPressure(fluid_pressure=value if ch == 'right' else 0.0)
                pubs[ch].publish(m)
            client.spin(0.02)
        assert client.wait_for(lambda: client.got['tip'], 10,
                               poke=lambda: cycle(ARM.channels, 40e3))
        assert client.wait_for(lambda: any(m.message.startswith('solved')
                                           for m in client.got['/softarm_estimator/status']), 5)
        n_tip = len(client.got['tip'])
        for _ in range(20):                       # 'left' dies, 'right' goes on
            cycle(['right'], 50e3)
        client.spin(0.3)
        status = client.got['/softarm_estimator/status'][-1]
        assert status.level == b'\x02' and "'left'" in status.message
        diag = client.got['/diagnostics'][-1].status[0]
        assert diag.level == b'\x02' and 'left' in diag.message
        assert len(client.got['tip']) <= n_tip + 2   # at most what was in flight


def test_absolute_fluid_pressure_with_pressure_reference_absolute():
    domain = 69
    with graph(domain, {'pressure_reference': 'absolute'}) as (node, client):
        client.listen(PointStamped, 'tip')
        pubs = {c: client.publisher(FluidPressure, f'pressure/{c}') for c in ARM.channels}
        assert all(client.wait_matched(p, 30) for p in pubs.values()), node.stop()[2]

        def cycle():
            for ch, gauge in (('left', 0.0), ('right', 80e3)):
                pubs[ch].publish(FluidPressure(fluid_pressure=101325.0 + gauge))  # stamp 0
        assert client.wait_for(lambda: client.got['tip'], 10, poke=cycle), node.stop()[2]
        msg = client.got['tip'][-1]
        ref = sm.solve(ARM, [0.0, 80e3]).tip_position
        got = np.array([msg.point.x, msg.point.y, msg.point.z])
        assert np.linalg.norm(got - ref) < EXACT
        assert msg.header.stamp.sec > 0                 # a zero input stamp: receive time


def test_a_best_effort_wrench_publisher_connects_and_is_applied():
    from rclpy.qos import qos_profile_sensor_data
    domain = 70
    with graph(domain, {'input_mode': 'array'}) as (node, client):
        client.listen(PointStamped, 'tip')
        pub = client.publisher(Float64MultiArray, 'pressures')
        wpub = client.publisher(WrenchStamped, 'tip_wrench', qos_profile_sensor_data)
        assert client.wait_matched(wpub, 30) and client.wait_matched(pub, 30), node.stop()[2]
        _wrench_out(client, wpub, 'softarm_base', (-0.5, 0.0, 0.0))
        msg = Float64MultiArray(data=[0.0, 60e3])
        ref = sm.solve(ARM, [0.0, 60e3], sm.Loads(tip_force=(-0.5, 0, 0))).tip_position

        def applied():
            # DDS orders messages per topic only: on a busy machine a pressure cycle may be
            # solved before the wrench callback ran (that tip is right, without the load);
            # the wrench must reach a later one.
            if not client.got['tip']:
                return False
            tip = client.got['tip'][-1].point
            return np.linalg.norm([tip.x - ref[0], tip.y - ref[1], tip.z - ref[2]]) < EXACT
        assert client.wait_for(applied, 10, poke=lambda: pub.publish(msg))


def test_tip_pose_carries_the_first_order_covariance_of_the_reported_variances():
    """tip_pose (PoseWithCovarianceStamped) while subscribed: the tip plate's pose and the
    6 x 6 covariance of sm.tip_covariance with each FluidPressure's own variance, or the
    pressure_variance parameter where a sensor reports 0, plus the model-error floor
    (model_position_sigma, model_rotation_sigma): full rank."""
    from geometry_msgs.msg import PoseWithCovarianceStamped
    domain = 72
    floor = np.diag([0.5e-3 ** 2] * 3 + [0.01 ** 2] * 3)
    with graph(domain, {'pressure_variance': 4e4, 'model_position_sigma': 0.5e-3,
                        'model_rotation_sigma': 0.01}) as (node, client):
        client.listen(PoseWithCovarianceStamped, 'tip_pose')
        pubs = {c: client.publisher(FluidPressure, f'pressure/{c}') for c in ARM.channels}
        assert all(client.wait_matched(p, 30) for p in pubs.values()), node.stop()[2]

        def cycle():
            pubs['left'].publish(FluidPressure(fluid_pressure=20e3, variance=0.0))
            pubs['right'].publish(FluidPressure(fluid_pressure=70e3, variance=1e6))
        assert client.wait_for(lambda: client.got['tip_pose'], 20, poke=cycle), node.stop()[2]
        msg = client.got['tip_pose'][-1]
    # Oracle sharing nothing with sm.tip_covariance: J diag(variances) J^T, with J the
    # central differences (100 Pa steps, solves to 1e-12 N) of the tip position and of the
    # tip plate's rotation vector by scipy (R(p) R(p0)^T), in the base frame.  Difference
    # error O(h^2): measured 9e-6 relative to the largest entry; bound 1e-4.
    from scipy.spatial.transform import Rotation
    st = sm.solve(ARM, [20e3, 70e3], tol=1e-12)
    r0 = Rotation.from_quat(st.plate_poses[-1, 3:])
    jac = np.zeros((6, 2))
    for j in range(2):
        sides = []
        for sign in (1, -1):
            p = np.array([20e3, 70e3])
            p[j] += sign * 100.0
            s = sm.solve(ARM, p, start=st, tol=1e-12)
            sides.append(np.concatenate([s.tip_position, (Rotation.from_quat(
                s.plate_poses[-1, 3:]) * r0.inv()).as_rotvec()]))
        jac[:, j] = (sides[0] - sides[1]) / 200.0
    want = jac @ np.diag([4e4, 1e6]) @ jac.T     # left reported 0: pressure_variance 4e4
    got = np.array(msg.pose.covariance).reshape(6, 6) - floor
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-4 * np.abs(want).max())
    assert np.linalg.matrix_rank(got + floor) == 6      # planar arm: rank 1 without the floor
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    np.testing.assert_allclose([p.x, p.y, p.z, o.x, o.y, o.z, o.w], st.plate_poses[-1],
                               atol=1e-9)
    assert got[0, 0] > 1e-8                      # (0.1 mm)^2 and more: not a zero matrix


def test_the_inverse_node_commands_pressures_for_a_target():
    """softarm_inverse on a real graph, kPa sensors (pressure_scale 1000): a target made by
    a forward solve at (20, 60) kPa gives per-channel, stamped commands in kPa whose
    forward solve puts the tip within 0.1 mm of it; a target in another frame, or out of
    reach (unreachable: hold), commands nothing (ERROR); parameters take effect at runtime
    (unreachable: closest, gravity, max_step_pa) or are refused (arm_config)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    domain = 73
    target = sm.solve(ARM, [20e3, 60e3]).tip_position
    with graph(domain, {'pressure_scale': 1000.0}, name='softarm_inverse') as (node, client):
        for ch in ARM.channels:
            client.listen(FluidPressure, f'pressure_command/{ch}')
        client.listen(DiagnosticStatus, '/softarm_inverse/status')
        client.listen(DiagnosticArray, '/diagnostics')
        pub = client.publisher(PointStamped, 'target_tip')
        assert client.wait_matched(pub, 30), node.stop()[2]

        def commands():
            return len(client.got['pressure_command/right'])

        def aim(point, frame='softarm_base', expect=True):
            n, k = commands(), len(client.got['/softarm_inverse/status'])
            msg = PointStamped()
            msg.header.frame_id = frame
            msg.point.x, msg.point.y, msg.point.z = (float(v) for v in point)
            pub.publish(msg)
            assert client.wait_for(lambda: len(client.got['/softarm_inverse/status']) > k,
                                   30), node.stop()[2]
            client.spin(0.2)
            assert (commands() > n) == expect, client.got['/softarm_inverse/status'][-1]
            status = client.got['/softarm_inverse/status'][-1]
            if not expect:
                return status, None
            msgs = [client.got[f'pressure_command/{ch}'][-1] for ch in ARM.channels]
            assert all(m.header.stamp.sec > 0 for m in msgs)           # stamped: now
            return status, 1e3 * np.array([m.fluid_pressure for m in msgs])   # kPa -> Pa

        def set_param(name, value):
            req = SetParameters.Request(parameters=[
                Parameter(name, value=value).to_parameter_msg()])
            return client.call(SetParameters, '/softarm_inverse/set_parameters',
                               req).results[0].successful
        status, cmd = aim(target)
        assert status.level == b'\x00' and 'reached' in status.message
        assert np.linalg.norm(sm.solve(ARM, cmd).tip_position - target) <= 1e-4
        assert client.got['/diagnostics'][-1].status[0].message == status.message
        status, _ = aim(target, frame='camera', expect=False)
        assert status.level == b'\x02'
        far = target + np.array([0.5, 0.0, 0.0])
        status, _ = aim(far, expect=False)                              # hold
        assert status.level == b'\x02' and 'holding' in status.message
        assert set_param('unreachable', 'closest')
        status, cmd = aim(far)
        assert status.level == b'\x01' and 'closest tip' in status.message
        assert not set_param('arm_config', 'planar_20mm')               # read-only
        assert not set_param('unreachable', 'maybe')
        # gravity takes effect: a target made under gravity is reached under gravity
        g = sm.Loads(gravity=(-9.81, 0.0, 0.0))
        target_g = sm.solve(ARM, [30e3, 50e3], g).tip_position
        assert set_param('gravity', [-9.81, 0.0, 0.0])
        status, cmd = aim(target_g)
        assert status.level == b'\x00', status.message
        assert np.linalg.norm(sm.solve(ARM, cmd, g).tip_position - target_g) <= 1e-4
        # max_step_pa: the command moves at most 5 kPa per channel towards the answer
        assert set_param('max_step_pa', 5000)
        before = cmd
        status, cmd = aim(sm.solve(ARM, [60e3, 5e3], g).tip_position)
        assert status.level == b'\x01' and 'rate-limited' in status.message
        assert np.abs(cmd - before).max() <= 5000.0 + 1e-6 and np.abs(cmd - before).max() > 4e3


def test_a_managed_node_waits_for_its_transitions_and_resets_on_request():
    """autostart false: no estimates until configure and activate (lifecycle_msgs
    services, as a lifecycle manager calls them); deactivate stops them; ~/reset makes the
    next cycle solve cold; check_branch compares each warm answer with a cold one."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from std_srvs.srv import Trigger
    domain = 78
    params = {'autostart': False, 'input_mode': 'array', 'diagnostics_period': 0.1,
              'check_branch': True, 'pressure_resolution': 0.0,
              'gravity': '[0.0, 0.0, -9.81]'}       # loaded: warm solves (unloaded: closed form)
    with graph(domain, params) as (node, client):
        name = '/softarm_estimator'

        def state():
            return client.call(GetState, f'{name}/get_state', timeout=30).current_state.label

        def change(tid):
            return client.call(ChangeState, f'{name}/change_state',
                               ChangeState.Request(transition=Transition(id=tid))).success

        def send(p_right):
            pub.publish(Float64MultiArray(data=[0.0, float(p_right)]))
            client.spin(0.05)
        client.listen(PointStamped, 'tip')
        client.listen(DiagnosticArray, '/diagnostics')
        pub = client.publisher(Float64MultiArray, 'pressures')
        assert state() == 'unconfigured', node.stop()[2]
        assert not client.call(Trigger, f'{name}/reset').success     # nothing to reset
        for _ in range(10):
            send(40e3)
        assert not client.got['tip'] and not client.got['/diagnostics']
        assert change(Transition.TRANSITION_CONFIGURE) and state() == 'inactive'
        # configure said 'preparing solver' while the kernels loaded, then 'inactive'
        assert client.wait_for(lambda: 'inactive' in _diag(client).get('_message', ''), 10)
        assert _diag(client)['_level'] == b'\x01'
        for _ in range(5):
            send(40e3)
        assert not client.got['tip'], 'an inactive node published an estimate'
        assert change(Transition.TRANSITION_ACTIVATE) and state() == 'active'
        assert client.wait_matched(pub, 30)
        p = iter(np.linspace(40e3, 45e3, 400))
        assert client.wait_for(lambda: len(client.got['tip']) >= 3, 10,
                               poke=lambda: send(next(p)))
        assert client.wait_for(lambda: _diag(client).get('start') == 'warm', 5,
                               poke=lambda: send(next(p)))
        d = _diag(client)
        assert d['check_branch'] == 'True' and d['branch'] == 'unique', d
        assert client.call(Trigger, f'{name}/reset').success
        n0 = len(client.got['tip'])
        send(next(p))
        assert client.wait_for(lambda: len(client.got['tip']) > n0, 5)
        client.got['/diagnostics'].clear()
        assert client.wait_for(lambda: _diag(client).get('resets') == '1', 5)
        assert _diag(client)['start'] == 'cold'      # the cycle after the reset
        assert change(Transition.TRANSITION_DEACTIVATE) and state() == 'inactive'
        client.spin(0.3)
        n1 = len(client.got['tip'])
        for _ in range(10):
            send(next(p))
        assert len(client.got['tip']) == n1, 'a deactivated node went on publishing'
        assert change(Transition.TRANSITION_CLEANUP) and state() == 'unconfigured'
        assert node.alive()


def test_estimation_fuses_a_tip_marker_into_an_estimated_wrench_on_a_real_graph():
    """estimation: tip_force on the spatial arm: measured_tip (PointStamped, base frame)
    from a solve with a tip force the node is not told; estimated_wrench converges to it,
    /diagnostics report the estimate, and silent markers mean open loop with a WARN."""
    from diagnostic_msgs.msg import DiagnosticStatus
    domain = 83
    arm = sm.load_arm('spatial_40mm')
    p = [50e3, 0.0, 20e3, 0.0, 0.0, 0.0]
    force = np.array([0.05, -0.03, -0.1])
    truth = sm.solve(arm, p, sm.Loads(gravity=(0.0, 0.0, -9.81), tip_force=tuple(force)))
    params = {'arm_config': 'spatial_40mm', 'input_mode': 'array', 'gravity': '[0.0,0.0,-9.81]',
              'estimation': 'tip_force', 'measured_tip_sigma': 3e-4,
              'measurement_timeout': 0.5, 'diagnostics_period': 0.2}
    with graph(domain, params) as (node, client):
        client.listen(WrenchStamped, 'estimated_wrench')
        client.listen(DiagnosticArray, '/diagnostics')
        client.listen(DiagnosticStatus, '/softarm_estimator/status')
        pub = client.publisher(Float64MultiArray, 'pressures')
        tip = client.publisher(PointStamped, 'measured_tip')
        assert client.wait_matched(pub, 60) and client.wait_matched(tip, 10), node.stop()[2]
        marker = PointStamped()
        marker.point.x, marker.point.y, marker.point.z = (float(v) for v in truth.tip_position)

        def cycle():
            tip.publish(marker)
            pub.publish(Float64MultiArray(data=p))
            client.spin(0.05)
        assert client.wait_for(lambda: len(client.got['estimated_wrench']) >= 40, 60,
                               poke=cycle), node.stop()[2]
        w = client.got['estimated_wrench'][-1].wrench.force
        got = np.array([w.x, w.y, w.z])
        # Noise-free markers (sigma 0.3 mm), 40 and more fused: the posterior sigma is
        # ~0.015 N per axis and the prior's pull on noise-free data ~(0.015 / 1)^2 of the
        # load; the rest is the random walk's lag.  Measured: 2.5e-4 N.
        np.testing.assert_allclose(got, force, atol=5e-3)
        assert client.wait_for(lambda: 'estimate_tip_force' in _diag(client), 5)
        d = _diag(client)
        assert int(d['estimation_fused']) >= 20 and d['estimation_observability_rank'] == '3 of 3'
        # Markers stop: after measurement_timeout the open-loop shape, WARN with the reason.
        for _ in range(30):
            pub.publish(Float64MultiArray(data=[v + 300.0 for v in p]))
            client.spin(0.05)
        last = client.got['/softarm_estimator/status'][-1]
        assert last.level == b'\x01' and 'open loop: measurements silent' in last.message


def test_a_measured_tip_pose_estimates_the_tip_moment_on_a_real_graph():
    """estimation: tip_force,tip_moment from measured_tip_pose (PoseStamped, base frame):
    the pose of a solve with a tip force and moment the node is not told; the moment of
    estimated_wrench meets it (a tip position alone cannot tell a moment from a force)."""
    domain = 84
    arm = sm.load_arm('spatial_40mm')
    p = [50e3, 0.0, 20e3, 0.0, 0.0, 0.0]
    force, moment = np.array([0.05, -0.03, -0.1]), np.array([0.004, -0.003, 0.002])
    truth = sm.solve(arm, p, sm.Loads(gravity=(0.0, 0.0, -9.81), tip_force=tuple(force),
                                      tip_moment=tuple(moment)), tol=1e-12)
    params = {'arm_config': 'spatial_40mm', 'input_mode': 'array', 'gravity': '[0.0,0.0,-9.81]',
              'estimation': 'tip_force,tip_moment', 'measured_tip_sigma': 2e-4,
              'measured_tip_rotation_sigma': 1e-3, 'measurement_timeout': 2.0}
    with graph(domain, params) as (node, client):
        client.listen(WrenchStamped, 'estimated_wrench')
        pub = client.publisher(Float64MultiArray, 'pressures')
        tip = client.publisher(PoseStamped, 'measured_tip_pose')
        assert client.wait_matched(pub, 60) and client.wait_matched(tip, 10), node.stop()[2]
        marker = PoseStamped()
        x = truth.plate_poses[-1]
        marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = (
            float(v) for v in x[:3])
        (marker.pose.orientation.x, marker.pose.orientation.y, marker.pose.orientation.z,
         marker.pose.orientation.w) = (float(v) for v in x[3:])

        def cycle():
            tip.publish(marker)
            pub.publish(Float64MultiArray(data=p))
            client.spin(0.05)
        assert client.wait_for(lambda: len(client.got['estimated_wrench']) >= 30, 60,
                               poke=cycle), node.stop()[2]
        w = client.got['estimated_wrench'][-1].wrench
        got = np.array([w.torque.x, w.torque.y, w.torque.z])
        # Noise-free poses, 30 and more fused: the same filter off the graph
        # (test_fusion) is within 0.001 N m of this moment; 0.003 N m is ~5 % of the
        # prior sigma and well below the moment itself on two axes.
        np.testing.assert_allclose(got, moment, atol=3e-3)
        assert np.abs(got).max() > 1e-3                     # a moment was estimated

