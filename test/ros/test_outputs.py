# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator's TF output (softarm_ros.outputs) with tf2_ros stood in for (it is not on
PyPI): the fixed base plate once on /tf_static, the other plates and the tip on /tf."""
import sys
import types

import numpy as np
import pytest

import softarm_model as sm
from softarm_ros.frames import arm_frames

rclpy = pytest.importorskip('rclpy')
from std_msgs.msg import String  # noqa: E402

from conftest import ros_env  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture()
def node(monkeypatch):
    import os
    for k, v in ros_env(79).items():
        if k.startswith('ROS_'):
            monkeypatch.setenv(k, v)
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=79)
    n = rclpy.create_node('softarm_outputs_test', context=ctx, namespace='arm1')
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def _tf2_stand_in(monkeypatch, sent):
    class _Broadcaster:
        def __init__(self, node):
            self.pub_tf = node.create_publisher(String, f'stand_in_{self.kind}', 1)

        def sendTransform(self, transforms):                       # noqa: N802 (tf2 API)
            sent[self.kind].append(transforms if isinstance(transforms, list)
                                   else [transforms])

    static = type('StaticTransformBroadcaster', (_Broadcaster,), {'kind': 'static'})
    dynamic = type('TransformBroadcaster', (_Broadcaster,), {'kind': 'dynamic'})
    monkeypatch.setitem(sys.modules, 'tf2_ros', types.SimpleNamespace(
        StaticTransformBroadcaster=static, TransformBroadcaster=dynamic))


def test_base_plate_on_tf_static_once_and_the_moving_frames_on_tf(node, monkeypatch):
    from rclpy.qos_overriding_options import QoSOverridingOptions

    from softarm_ros.outputs import Outputs
    sent = {'static': [], 'dynamic': []}
    _tf2_stand_in(monkeypatch, sent)
    arm = sm.load_arm('planar_two_segment')
    frames = arm_frames(namespace=node.get_namespace())
    out = Outputs(node, arm, QoSOverridingOptions.with_default_policies(), frames)
    (static,) = sent['static']
    assert [(t.header.frame_id, t.child_frame_id) for t in static] == [
        ('arm1/base', 'arm1/plate_0')]
    tr, q = static[0].transform.translation, static[0].transform.rotation
    assert (tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w) == (0, 0, 0, 0, 0, 0, 1)
    st = sm.solve(arm, {'base_right': 50e3, 'tip_left': 30e3})
    for k in range(2):
        out.estimate(st, 1_000_000_000 + k, backbone=False)
    assert len(sent['static']) == 1 and len(sent['dynamic']) == 2
    dyn = sent['dynamic'][-1]
    n = len(st.plate_poses)
    assert [t.child_frame_id for t in dyn] == [f'arm1/plate_{k}' for k in range(1, n)] + [
        'arm1/tip']
    assert all(t.header.frame_id == 'arm1/base' for t in dyn)
    tip = dyn[-1].transform.translation
    assert np.allclose([tip.x, tip.y, tip.z], st.tip_position, rtol=0, atol=1e-15)
    out.destroy()
    assert out.tf is None and out.tf_static is None


def test_without_tf2_ros_the_node_warns(node, monkeypatch):
    from rclpy.qos_overriding_options import QoSOverridingOptions

    from softarm_ros.outputs import Outputs
    monkeypatch.setitem(sys.modules, 'tf2_ros', None)      # import fails
    said = []
    monkeypatch.setattr(node.get_logger(), 'warn', lambda m, **k: said.append(m))
    out = Outputs(node, sm.load_arm('planar_30mm'),
                  QoSOverridingOptions.with_default_policies(), arm_frames())
    assert out.tf is None and any('tf2_ros not importable' in m for m in said)


def test_diagnostics_say_preparing_solver_while_the_kernels_compile(monkeypatch):
    """configure prepares the kernels (minutes on a first start after install): meanwhile
    /diagnostics carries WARN "preparing solver" every diagnostics_period, so the node is
    never silent (a 1.5 s warm_up stands in for the compile)."""
    import threading
    import time

    from diagnostic_msgs.msg import DiagnosticArray

    from rosgraph import Client
    from softarm_ros.estimator_node import EstimatorNode
    for k, v in ros_env(81).items():
        if k.startswith('ROS_'):
            monkeypatch.setenv(k, v)
    real = sm.warm_up

    def slow(arm=None):
        time.sleep(1.5)
        return real(arm)
    monkeypatch.setattr(sm, 'warm_up', slow)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=81, args=['--ros-args', '-p', 'autostart:=false',
                                               '-p', 'diagnostics_period:=0.2'])
    node = EstimatorNode(context=ctx)
    client = Client(81)
    try:
        client.listen(DiagnosticArray, '/diagnostics')
        worker = threading.Thread(target=node.trigger_configure)
        worker.start()
        client.spin(2.5)
        worker.join(10)
    finally:
        client.close()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    said = [m.status[0] for m in client.got['/diagnostics']]
    preparing = [s for s in said if s.message.startswith('preparing solver')]
    assert len(preparing) >= 3 and all(s.level == b'\x01' for s in preparing), [
        s.message for s in said]


def test_a_configure_that_fails_unexpectedly_is_reported_and_undone(monkeypatch):
    """An error other than a configuration error in configure (rclpy would swallow it)
    is logged, undone (no publishers, no timer), and the transition fails; the next
    configure succeeds."""
    from softarm_ros import estimator_node
    for k, v in ros_env(82).items():
        if k.startswith('ROS_'):
            monkeypatch.setenv(k, v)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=82, args=['--ros-args', '-p', 'autostart:=false'])
    node = estimator_node.EstimatorNode(context=ctx)
    try:
        real = estimator_node.Outputs

        def broken(*a, **k):
            raise RuntimeError('a broken output stage')
        monkeypatch.setattr(estimator_node, 'Outputs', broken)
        said = []
        monkeypatch.setattr(node.get_logger(), 'error', lambda m, **k: said.append(m))
        from rclpy.lifecycle import TransitionCallbackReturn
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert node.core is None and node._diag_timer is None
        assert any('broken output stage' in m for m in said)
        monkeypatch.setattr(estimator_node, 'Outputs', real)
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.core is not None
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
