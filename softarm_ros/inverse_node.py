# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""softarm_inverse: pressures that put the arm's tip at a target, for tracking a path.

Subscribes ``target_tip`` (geometry_msgs/PointStamped in ``base_frame``); publishes
``pressure_command`` (std_msgs/Float64MultiArray, Pa, the arm file's channel order) and a
``diagnostic_msgs/DiagnosticStatus`` on ``~/status`` for every target: reached, the
closest reachable tip (published, WARN, with the distance), or rejected (nothing
published, ERROR).  Each target warm-starts from the previous answer
(:func:`softarm_model.inverse`).  Loads and solver settings are the estimator's
parameters (one parameter file serves both nodes).
"""
from __future__ import annotations

import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

import softarm_model as sm

from .inputs import InputConfig, coerce
from .noderun import run_node
from .outputs import RELIABLE
from .parameters import BY_NAME, ParamSpec, check, descriptor

#: The estimator's parameters this node reads, plus its own.
SHARED = ('arm_config', 'base_frame', 'tf_prefix', 'steps', 'tolerance', 'gravity',
          'cable_tension', 'cable_anchor', 'friction_mu', 'friction_direction')
OWN = (ParamSpec('target_tolerance', 1e-4, 'm: a target is reached within this distance',
                 1e-7, 0.1),)


class InverseNode(Node):
    """Thin ROS edge around :func:`softarm_model.inverse`."""

    def __init__(self, **kwargs):
        super().__init__('softarm_inverse', **kwargs)
        self.specs = {s.name: s for s in OWN} | {n: BY_NAME[n] for n in SHARED}
        for spec in self.specs.values():
            self.declare_parameter(spec.name, spec.default, descriptor(spec))
        values = {n: coerce(n, self.get_parameter(n).value) for n in self.specs}
        bad = [why for n, v in values.items() if (why := check(n, v))]
        tol = values['target_tolerance']
        if not (isinstance(tol, float) and 1e-7 <= tol <= 0.1):
            bad.append(f'target_tolerance={tol!r} outside [1e-07, 0.1] m')
        if bad:
            raise sm.ConfigError('; '.join(bad), source='parameters')
        self.arm = sm.load_arm(values['arm_config'])
        self.config = InputConfig.from_values({k: v for k, v in values.items()
                                               if k in SHARED}, namespace=self.get_namespace())
        self.tol, self.frame, self.last = tol, self.config.base_frame, None
        self.pub = self.create_publisher(Float64MultiArray, 'pressure_command', RELIABLE)
        self.status = self.create_publisher(DiagnosticStatus, '~/status', RELIABLE)
        self.get_logger().info(f'solver ready in {sm.warm_up(self.arm):.1f} s')
        self.create_subscription(PointStamped, 'target_tip', self._on_target, 1)
        self.get_logger().info(f'arm {self.arm.name!r}, channels {list(self.arm.channels)}, '
                               f'targets in {self.frame}')

    def _report(self, level: int, message: str):
        self.status.publish(DiagnosticStatus(
            level=bytes([level]), name=f'{self.get_fully_qualified_name()}: inverse',
            message=message, hardware_id=self.arm.name))

    def _on_target(self, msg: PointStamped):
        target = np.array([msg.point.x, msg.point.y, msg.point.z], float)
        if msg.header.frame_id not in (self.frame, ''):
            return self._reject(f'target in frame {msg.header.frame_id!r}; expected '
                                f'{self.frame!r}')
        if not np.all(np.isfinite(target)):
            return self._reject(f'non-finite target {target.tolist()}')
        try:
            r = sm.inverse(self.arm, target, self.config.scene, start=self.last, tol=self.tol,
                           steps=self.config.settings.steps,
                           solve_tol=self.config.settings.tolerance)
        except sm.SoftarmError as err:
            return self._reject(str(err))
        if not np.all(np.isfinite(r.pressures)) or not math.isfinite(r.tip_error):
            self.last = None
            return self._reject('no equilibrium found for this target')
        self.last = r
        self.pub.publish(Float64MultiArray(data=[float(p) for p in r.pressures]))
        if r.reachable:
            self._report(0, f'reached within {1e3 * r.tip_error:.3f} mm in '
                            f'{1e3 * r.time_s:.1f} ms')
        else:
            self._report(1, f'unreachable: closest tip {1e3 * r.tip_error:.1f} mm away '
                            f'(commanded)')

    def _reject(self, why: str):
        self.get_logger().warn(f'target skipped: {why}', throttle_duration_sec=2.0)
        self._report(2, f'target skipped: {why}')


def main(args=None) -> int:
    """Entry point of ``softarm_inverse`` (``ros2 run softarm_ros softarm_inverse``)."""
    return run_node(InverseNode, 'softarm_inverse', args)


if __name__ == '__main__':
    sys.exit(main())
