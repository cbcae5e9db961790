# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""softarm_inverse: pressures that put the arm's tip at a target, for closing a loop.

Subscribes ``target_tip`` (geometry_msgs/PointStamped in the arm's base frame,
:mod:`softarm_ros.frames`).  Publishes the command per channel on
``pressure_command/<channel>`` (sensor_msgs/FluidPressure, stamped, in the estimator's input
units and reference: the inverse of its ``pressure_scale`` / ``pressure_reference`` /
``pressure_offset`` conversion and, where the arm file has a ``calibration:`` block, of its
steady-state gain and offset, so a controller that regulates those sensors to the
command puts the model pressures there), a ``DiagnosticStatus`` on ``~/status`` and a
``/diagnostics`` array per target.

* Reached: the command, OK.
* Unreachable (the closest tip farther than ``target_tolerance``): ``unreachable: hold``
  (default) commands nothing and reports ERROR; ``closest`` commands the closest tip's
  pressures with a WARN.
* ``max_step_pa`` > 0 limits each channel's change from the previous command: each target
  moves the command at most that far towards its answer (WARN "rate-limited"), so a
  target must be published until the command arrives (a streamed path does so).
* A target in another frame, non-finite, or with no equilibrium: nothing commanded, ERROR.

Each target warm-starts from the previous answer (:func:`softarm_model.inverse`); the
cold-start library is built at start-up (and again when the loads change), not at the
first target.  Every parameter takes effect at runtime except ``arm_config``,
``base_frame`` and ``tf_prefix`` (read-only).  Loads and solver settings are the
estimator's parameters (one parameter file serves both nodes).
"""
from __future__ import annotations

import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure

import softarm_model as sm

from . import conversions as cv
from .inputs import InputConfig, coerce
from .noderun import run_node
from .outputs import RELIABLE
from .parameters import BY_NAME, INVERSE_SHARED, ParamSpec, check, descriptor

#: The estimator's parameters this node reads (:data:`.parameters.INVERSE_SHARED`), plus
#: its own.
SHARED = INVERSE_SHARED
READ_ONLY = ('arm_config', 'base_frame', 'tf_prefix')
OWN = (ParamSpec('target_tolerance', 1e-4, 'm: a target is reached within this distance',
                 1e-7, 0.1),
       ParamSpec('unreachable', 'hold', "a target out of reach: 'hold' commands nothing "
                 "(ERROR), 'closest' commands the closest tip's pressures (WARN)",
                 choices=('hold', 'closest')),
       ParamSpec('max_step_pa', 0.0, 'Pa: the largest change of a channel\'s command from '
                 'the previous one (0: no limit)', 0.0, 1e7))


def command_readings(p_model, config: InputConfig, calibration, channels) -> np.ndarray:
    """The sensor readings [input units] at which the estimator sees model pressures
    ``p_model`` [Pa]: the steady-state inverse of the arm's calibration (``p_model = gain p
    + offset``: no lag at rest), then of the input conversion (``gauge = scale x reading -
    offset``)."""
    p = np.asarray(p_model, float).copy()
    if calibration is not None:
        for k, name in enumerate(channels):
            c = calibration.channel(name)
            p[k] = (p[k] - c.offset_pa) / c.gain
    return (p + config.offset_pa) / config.scale


class InverseNode(Node):
    """Thin ROS edge around :func:`softarm_model.inverse` (module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('softarm_inverse', **kwargs)
        self.specs = {s.name: s for s in OWN} | {n: BY_NAME[n] for n in SHARED}
        for spec in self.specs.values():
            d = descriptor(spec)
            d.read_only = spec.name in READ_ONLY
            self.declare_parameter(spec.name, spec.default, d)
        values = {n: self._coerce(n, self.get_parameter(n).value) for n in self.specs}
        bad = [why for n, v in values.items() if (why := self._check(n, v))]
        if bad:
            raise sm.ConfigError('; '.join(bad), source='parameters')
        self.arm = sm.load_arm(values['arm_config'])
        self.values, self.sent = values, None
        self._apply(values)
        self.frame = self.config.base_frame
        self.commands = {ch: self.create_publisher(FluidPressure, f'pressure_command/{ch}',
                                                   RELIABLE) for ch in self.arm.channels}
        self.status = self.create_publisher(DiagnosticStatus, '~/status', RELIABLE)
        self.diag = self.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
        self.get_logger().info(f'solver ready in {sm.warm_up(self.arm):.1f} s')
        self._prepare()
        self.add_on_set_parameters_callback(self._on_parameters)
        self.create_subscription(PointStamped, 'target_tip', self._on_target, 1)
        self.get_logger().info(f'arm {self.arm.name!r}, channels {list(self.arm.channels)}, '
                               f'targets in {self.frame}, unreachable: '
                               f'{self.values["unreachable"]}')

    # ----------------------------------------------------------------- parameters

    def _coerce(self, name, value):
        return coerce(name, value, self.specs.get(name))    # -p max_step_pa:=5000

    def _check(self, name, value):
        return check(name, value, self.specs.get(name))

    def _apply(self, values):
        self.config = InputConfig.from_values({k: v for k, v in values.items()
                                               if k in BY_NAME}, namespace=self.get_namespace())
        self.tol = float(values['target_tolerance'])

    def _prepare(self):
        """Build the cold-start library for the current loads and settings (one inverse to
        the unpressurized tip), so that no target pays for it; then forget its answer."""
        zero = sm.solve(self.arm, np.zeros(len(self.arm.channels)), self.config.scene,
                        steps=self.config.settings.steps, tol=self.config.settings.tolerance)
        if zero.converged:
            self._inverse(zero.tip_position, None)
        self.last = None             # (the last command stays: max_step_pa holds across)

    def _on_parameters(self, params) -> SetParametersResult:
        changes = {p.name: self._coerce(p.name, p.value) for p in params}
        for name, value in changes.items():
            why = (f'{name} is read-only (restart the node)' if name in READ_ONLY
                   else self._check(name, value))
            if why:
                return SetParametersResult(successful=False, reason=why)
        values = dict(self.values, **{k: v for k, v in changes.items() if k in self.specs})
        try:
            old_scene = self.config.scene
            self._apply(values)
        except sm.SoftarmError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self.values = values
        if self.config.scene != old_scene:
            self._prepare()                     # another load case: a library of its own
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- targets

    def _inverse(self, target, start):
        return sm.inverse(self.arm, target, self.config.scene, start=start, tol=self.tol,
                          steps=self.config.settings.steps,
                          solve_tol=self.config.settings.tolerance)

    def _on_target(self, msg: PointStamped):
        target = np.array([msg.point.x, msg.point.y, msg.point.z], float)
        if msg.header.frame_id not in (self.frame, ''):
            return self._report(2, f'target in frame {msg.header.frame_id!r}; expected '
                                   f'{self.frame!r}: nothing commanded', target)
        if not np.all(np.isfinite(target)):
            return self._report(2, f'non-finite target {target.tolist()}: nothing '
                                   'commanded', target)
        try:
            r = self._inverse(target, self.last)
        except sm.SoftarmError as err:
            return self._report(2, f'{err}: nothing commanded', target)
        if not np.all(np.isfinite(r.pressures)) or not math.isfinite(r.tip_error):
            self.last = None
            return self._report(2, 'no equilibrium found for this target: nothing commanded',
                                target)
        if not r.reachable and self.values['unreachable'] == 'hold':
            return self._report(2, f'unreachable: the closest tip is {1e3 * r.tip_error:.1f} '
                                   'mm away; holding (nothing commanded; unreachable: '
                                   'closest commands it)', target, r)
        self.last = r
        cmd, limited = np.asarray(r.pressures, float), False
        step = float(self.values['max_step_pa'])
        if step > 0 and self.sent is not None:
            moved = np.clip(cmd, self.sent - step, self.sent + step)
            limited = bool(np.any(moved != cmd))
            cmd = moved
        self._command(cmd)
        if limited:
            self._report(1, f'rate-limited to max_step_pa = {step:g} Pa per channel (the '
                            'answer is further on)', target, r, cmd)
        elif r.reachable:
            self._report(0, f'reached within {1e3 * r.tip_error:.3f} mm in '
                            f'{1e3 * r.time_s:.1f} ms', target, r, cmd)
        else:
            self._report(1, f'unreachable: closest tip {1e3 * r.tip_error:.1f} mm away '
                            '(commanded: unreachable is closest)', target, r, cmd)

    def _command(self, p_model):
        stamp = self.get_clock().now().nanoseconds
        readings = command_readings(p_model, self.config, getattr(self.arm, 'calibration',
                                                                  None), self.arm.channels)
        for ch, value in zip(self.arm.channels, readings):
            m = FluidPressure(fluid_pressure=float(value))
            cv.fill_stamp(m.header.stamp, stamp)
            m.header.frame_id = self.frame
            self.commands[ch].publish(m)
        self.sent = np.asarray(p_model, float).copy()

    def _report(self, level: int, message: str, target, r=None, cmd=None):
        said = f'target {np.round(1e3 * target, 2).tolist()} mm: {message}'
        if level == 2:          # (one call site per severity: rclpy's throttling needs it)
            self.get_logger().error(said, throttle_duration_sec=2.0)
        elif level == 1:
            self.get_logger().warn(said, throttle_duration_sec=2.0)
        name = f'{self.get_fully_qualified_name()}: inverse'
        values = [KeyValue(key='target_m', value=','.join(f'{v:.6g}' for v in target))]
        if r is not None:
            values += [KeyValue(key='tip_error_mm', value=f'{1e3 * r.tip_error:.4f}'),
                       KeyValue(key='reachable', value=str(bool(r.reachable))),
                       KeyValue(key='time_ms', value=f'{1e3 * r.time_s:.2f}')]
        if cmd is not None:
            values.append(KeyValue(key='command_pa', value=','.join(f'{v:.1f}' for v in cmd)))
        status = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                                  hardware_id=self.arm.name, values=values)
        self.status.publish(status)
        arr = DiagnosticArray(status=[status])
        cv.fill_stamp(arr.header.stamp, self.get_clock().now().nanoseconds)
        self.diag.publish(arr)


def main(args=None) -> int:
    """Entry point of ``softarm_inverse`` (``ros2 run softarm_ros softarm_inverse``)."""
    return run_node(InverseNode, 'softarm_inverse', args)


if __name__ == '__main__':
    sys.exit(main())
