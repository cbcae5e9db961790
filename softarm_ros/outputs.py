# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator's outputs: publishers, TF, the per-cycle status and /diagnostics.

Messages are filled by :mod:`softarm_ros.conversions` (pure functions, tested without
ROS); this class only owns the publishers and decides what a subscriber-less topic skips.
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Point,
    PointStamped,
    Pose,
    PoseArray,
    PoseStamped,
    PoseWithCovarianceStamped,
    TransformStamped,
)
from nav_msgs.msg import Path
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

import softarm_model as sm

from . import conversions as cv
from .covariance import model_error, tip_pose_covariance

__all__ = ['RELIABLE', 'Outputs']

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class Outputs:
    """Publishers of one estimator node (all names relative, so namespaces apply)."""

    def __init__(self, node, arm: sm.Arm, qos_override, frames):
        self.node, self.arm, self.frames = node, arm, frames
        self.floor = model_error(arm)
        self.poses = node.create_publisher(PoseArray, 'plate_poses', RELIABLE,
                                           qos_overriding_options=qos_override)
        self.tip = node.create_publisher(PointStamped, 'tip', RELIABLE,
                                         qos_overriding_options=qos_override)
        self.tip_pose = node.create_publisher(PoseWithCovarianceStamped, 'tip_pose', RELIABLE,
                                              qos_overriding_options=qos_override)
        self.path = node.create_publisher(Path, 'backbone', RELIABLE)
        self.markers = node.create_publisher(MarkerArray, 'markers', RELIABLE)
        self.diag = node.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
        self.status_pub = node.create_publisher(DiagnosticStatus, '~/status', RELIABLE)
        self.tf, self.tf_static = self._tf_broadcasters()

    def destroy(self):
        """Destroy the publishers (a lifecycle cleanup; configure creates them again)."""
        for pub in (self.poses, self.tip, self.tip_pose, self.path, self.markers, self.diag,
                    self.status_pub):
            self.node.destroy_publisher(pub)
        for tf in (self.tf, self.tf_static):
            if tf is not None:
                self.node.destroy_publisher(tf.pub_tf)
        self.tf = self.tf_static = None

    def _tf_broadcasters(self):
        """tf2_ros's broadcasters where it is importable (a lab machine), else None; the
        fixed base plate goes on /tf_static once (``<prefix>base -> <prefix>plate_0``)."""
        try:
            from tf2_ros import StaticTransformBroadcaster, TransformBroadcaster
        except ImportError:
            self.node.get_logger().warn('tf2_ros not importable: plate and tip frames are '
                                        'not broadcast on /tf (install ros-jazzy-tf2-ros)')
            return None, None
        static = StaticTransformBroadcaster(self.node)
        t = TransformStamped()
        cv.fill_stamp(t.header.stamp, self.node.get_clock().now().nanoseconds)
        t.header.frame_id, t.child_frame_id = self.frames.base, self.frames.plate(0)
        t.transform.rotation.w = 1.0
        static.sendTransform(t)
        return TransformBroadcaster(self.node), static

    def wants_covariance(self) -> bool:
        """tip_pose has a subscriber: solve with sensitivities (else skipped)."""
        return self.tip_pose.get_subscription_count() > 0

    def estimate(self, st: sm.ArmState, stamp_ns: int, backbone: bool,
                 variances=None, force_sigma_n: float = 0.0, tip_covariance=None) -> set:
        """Publish one estimate; returns which optional outputs were computed.

        ``variances`` [Pa^2] per channel give ``tip_pose``'s covariance
        (:func:`softarm_ros.covariance.tip_pose_covariance`: first order without the
        +-2 sigma check, the tip-force noise ``force_sigma_n`` [N], the model floor);
        ``tip_covariance`` (6 x 6) is used instead where given (a fused estimate's)."""
        frame = self.frames.base
        self.poses.publish(cv.fill_pose_array(PoseArray(), st, frame, stamp_ns, Pose))
        self.tip.publish(cv.fill_point(PointStamped(), st.tip_position, frame, stamp_ns))
        drawn = set()
        if tip_covariance is not None:
            if self.wants_covariance():
                drawn.add('covariance')
                self.tip_pose.publish(cv.fill_pose_covariance(
                    PoseWithCovarianceStamped(), st, tip_covariance, frame, stamp_ns))
        elif (st.sensitivities is not None and variances is not None
              and self.wants_covariance()):
            cov = tip_pose_covariance(st, variances, self.floor, force_sigma_n)
            if cov is not None:
                drawn.add('covariance')
                self.tip_pose.publish(cv.fill_pose_covariance(PoseWithCovarianceStamped(), st,
                                                              cov, frame, stamp_ns))
        if self.tf is not None:
            self.tf.sendTransform(cv.fill_transforms(st, self.frames, stamp_ns,
                                                     TransformStamped))
        if not backbone:
            return drawn
        if self.path.get_subscription_count() > 0:          # skip what nobody draws
            drawn.add('backbone')
            self.path.publish(cv.fill_path(Path(), st, frame, stamp_ns, PoseStamped))
        if self.markers.get_subscription_count() > 0:
            drawn.add('markers')
            self.markers.publish(cv.fill_markers(MarkerArray(), st, self.arm, frame,
                                                 stamp_ns, Marker, Point, ColorRGBA))
        return drawn

    def status(self, level: int, message: str, sample=None):
        """One DiagnosticStatus per cycle on ~/status: solved, or why nothing was published
        (so "no solution" reads differently from "no input").  With the cycle's ``sample``
        its values say which input it was: ``stamp_ns`` (the estimate's stamp) and
        ``input_stamps_ns`` (each channel's reading, channel order, comma-separated)."""
        values = [] if sample is None else [
            KeyValue(key='stamp_ns', value=str(int(sample.stamp_ns))),
            KeyValue(key='input_stamps_ns',
                     value=','.join(str(int(t)) for t in sample.input_stamps))]
        self.status_pub.publish(DiagnosticStatus(
            level=bytes([level]), name=f'{self.node.get_fully_qualified_name()}: estimate',
            message=message, hardware_id=self.arm.name, values=values))

    def diagnostics(self, level: int, message: str, values: dict, now_ns: int):
        """/diagnostics: the solver status with every statistic as a key-value."""
        msg = DiagnosticArray()
        cv.fill_stamp(msg.header.stamp, now_ns)
        fqn = self.node.get_fully_qualified_name()
        status = DiagnosticStatus(level=bytes([level]), name=f'{fqn}: solver', message=message,
                                  hardware_id=f'{fqn} ({self.arm.name})')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        msg.status = [status]
        self.diag.publish(msg)
