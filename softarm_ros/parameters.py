# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The estimator's parameters, declared once: name, default, unit in the description, range.

``config/softarm_estimator.yaml`` must use exactly these names (a test checks it).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

import softarm_model as sm

from .estimator_core import MAX_VARIANCE_PA2

__all__ = ['ParamSpec', 'SPECS', 'INVERSE_SHARED', 'check', 'descriptor']


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: default, description (with unit), numeric range or allowed strings."""

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple = ()
    read_only: bool = False


SPECS = (
    ParamSpec('arm_config', 'planar_30mm', 'arm YAML file path, or the name of a bundled arm',
              read_only=True),
    ParamSpec('base_frame', '', 'frame_id of every output (the arm base plate); empty: '
              '<prefix>base (softarm_ros.frames: prefix tf_prefix, else the namespace, else '
              'softarm_)'),
    ParamSpec('tip_frame', '', 'frame of the tip plate: a wrench stamped in it is a follower '
              'load; empty: <prefix>tip'),
    ParamSpec('input_mode', 'per_channel', "pressure input: 'per_channel' FluidPressure "
              "topics pressure/<channel>, or 'array' (one topic 'pressures')",
              choices=('per_channel', 'array'), read_only=True),
    ParamSpec('array_type', 'float64', "element type of the 'pressures' array topic",
              choices=('float64', 'float32'), read_only=True),
    ParamSpec('pressure_scale', 1.0, 'multiplies incoming pressures to Pa (1000 for kPa)',
              1e-6, 1e9),
    ParamSpec('pressure_reference', 'gauge', "'gauge': inputs are gauge pressure; "
              "'absolute': ambient_pressure is subtracted (FluidPressure is absolute by its "
              "definition; the model takes gauge pressure)", choices=('gauge', 'absolute')),
    ParamSpec('ambient_pressure', 101325.0, 'Pa subtracted from scaled inputs when '
              "pressure_reference is 'absolute'", 0.0, 2e5),
    ParamSpec('pressure_offset', 0.0, 'Pa subtracted from scaled inputs (a sensor offset)',
              -1e6, 1e6),
    ParamSpec('pressure_tolerance', 1000.0, 'Pa beyond [0, p_max] still accepted (clamped '
              'below 0, flagged above p_max)', 0.0, 1e6),
    ParamSpec('pressure_variance', 275.0 ** 2, 'Pa^2 of each pressure reading where the '
              'sensor reports variance 0 (or sends an array): the tip_pose covariance; '
              'default (0.275 kPa)^2, TruStability accuracy taken as 2 sigma', 0.0,
              MAX_VARIANCE_PA2),
    ParamSpec('pressure_resolution', 200.0, 'Pa; inputs unchanged within this reuse the last '
              'result', 0.0, 1e6),
    ParamSpec('max_rate_hz', 500.0, 'cap on solves per second', 0.1, 10000.0),
    ParamSpec('load_timeout', 1.0, 's after which a tip wrench is dropped for the configured '
              'loads (0: never)', 0.0, 3600.0),
    ParamSpec('channel_timeout', 0.1, 's after which a silent channel is a sensor fault '
              '(no estimate, ERROR naming it)', 0.001, 60.0),
    ParamSpec('stale_timeout', 1.0, 's without any input after which diagnostics go STALE',
              0.01, 3600.0),
    ParamSpec('fault_hold', 2.0, 's a fault keeps its diagnostic level after it was last '
              'seen', 0.0, 3600.0),
    ParamSpec('steps', sm.DEFAULT_STEPS, 'RK4 steps per segment (solver resolution)', 1, 2000),
    ParamSpec('tolerance', sm.DEFAULT_TOL, 'shooting residual tolerance in N',
              *sm.TOL_RANGE),
    ParamSpec('publish_backbone', True, 'publish backbone (nav_msgs/Path) and markers while '
              'subscribed'),
    ParamSpec('gravity', [0.0, 0.0, 0.0], 'gravity in the base frame, m/s^2 (all zero: none)'),
    ParamSpec('cable_tension', 0.0, 'N pulling the tip toward cable_anchor (0: no cable)',
              0.0, 1e4),
    ParamSpec('cable_anchor', [0.0, 0.0, 1.0], 'cable anchor (pulley) in the base frame, m'),
    ParamSpec('friction_mu', 0.0, 'friction coefficient of the Eq. 30 tip load (0: none)',
              0.0, 10.0),
    ParamSpec('friction_direction', [-1.0, 0.0, 0.0], 'direction of the friction tip load, '
              'base frame'),
    ParamSpec('tf_prefix', '', 'prefix of the arm\'s frames, verbatim (<prefix>base, '
              '<prefix>plate_<k>, <prefix>tip); empty: the node namespace and a slash, or '
              'softarm_ outside one', read_only=True),
    ParamSpec('diagnostics_period', 1.0, 's between /diagnostics messages', 0.05, 60.0),
    ParamSpec('model_position_sigma', -1.0, 'm per axis: the model-error floor of the '
              'tip_pose covariance; negative: the arm file\'s calibration model_error, else '
              '5 mm '
              '(softarm_ros.covariance)', -1.0, 1.0),
    ParamSpec('model_rotation_sigma', -1.0, 'rad per axis: the rotation floor of the '
              'tip_pose covariance; negative: 0.05 rad', -1.0, 3.2),
    ParamSpec('wrench_force_sigma', 0.0, 'N per axis of the tip force (wrench or configured '
              'load) in the tip_pose covariance; 0: none (> 0 costs the tip-force '
              'sensitivities)', 0.0, 1e3),
    ParamSpec('check_branch', False, 'after each warm solve also solve cold and count the '
              'cycles whose two answers differ (multiple_equilibria in /diagnostics); about '
              'doubles the solve time'),
    ParamSpec('autostart', True, 'configure and activate the lifecycle node at start-up '
              '(false: wait for lifecycle transitions, e.g. from a lifecycle manager)',
              read_only=True),
    ParamSpec('estimation', 'off', "'off', or the unknowns to estimate from measured_tip "
              "and imu/plate_<k>, comma-separated (sm.estimate's names: tip_force, "
              'tip_moment, point_force:<k>, pressure_offset, force_scale, '
              'gravity_direction); publishes estimated_wrench and the fused shape',
              read_only=True),
    ParamSpec('imu_plates', '', 'plates with an IMU (sensor_msgs/Imu on imu/plate_<k>), '
              "comma-separated indices; '': none", read_only=True),
    ParamSpec('measured_tip_sigma', 1e-3, 'm per axis of a measured_tip (PointStamped '
              'carries no covariance) or measured_tip_pose position', 1e-9, 1.0),
    ParamSpec('measured_tip_rotation_sigma', 0.02, 'rad per axis of a measured_tip_pose '
              "(PoseStamped, base frame) orientation: the tip plate's small rotation",
              1e-6, 3.0),
    ParamSpec('imu_sigma', 0.02, 'per axis of an IMU\'s gravity direction (about rad) '
              'where its linear_acceleration_covariance is zero', 1e-6, 1.0),
    ParamSpec('measurement_timeout', 1.0, 's after which silent measurements mean the '
              'open-loop estimate is published (WARN)', 0.01, 3600.0),
    ParamSpec('estimation_process_noise', 0.01, 'random walk of each unknown per sqrt(s), '
              'as a fraction of its default prior sigma (0.01: 0.01 N/sqrt(s) for a tip '
              'force of prior sigma 1 N, 100 Pa/sqrt(s) for a pressure offset)', 0.0, 1e3),
)
BY_NAME = {s.name: s for s in SPECS}
#: The estimator's parameters softarm_inverse reads too (the same arm, loads and input
#: conversion).
INVERSE_SHARED = ('arm_config', 'base_frame', 'tf_prefix', 'steps', 'tolerance', 'gravity',
                  'cable_tension', 'cable_anchor', 'friction_mu', 'friction_direction',
                  'pressure_scale', 'pressure_reference', 'ambient_pressure',
                  'pressure_offset')


def _number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def check(name: str, value, spec: ParamSpec | None = None) -> str | None:
    """Return why ``value`` is not allowed for parameter ``name`` (None if it is), by
    ``spec`` (default: the estimator's, :data:`SPECS`; another node passes its own).

    Types are strict, as in the model: a number is an int or a float (not a bool, not a
    string), a vector is a list of 3 finite numbers (rclpy gives an ``array('d')``), a
    flag is a bool."""
    spec = spec if spec is not None else BY_NAME.get(name)
    if spec is None:
        return None
    d = spec.default
    if isinstance(d, bool):
        if not isinstance(value, (bool, np.bool_)):
            return f'{name}={value!r}: expects true or false ({spec.description})'
    elif isinstance(d, float):
        if not _number(value) or not math.isfinite(value):
            return f'{name}={value!r}: expects a finite number ({spec.description})'
    elif isinstance(d, int):
        if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
            return f'{name}={value!r}: expects an integer ({spec.description})'
    elif isinstance(d, str):
        if not isinstance(value, str):
            return f'{name}={value!r}: expects a string ({spec.description})'
    elif isinstance(d, list):
        if (isinstance(value, (str, bytes, dict)) or not hasattr(value, '__len__')
                or len(value) != 3
                or not all(_number(v) and math.isfinite(v) and abs(v) < 1e9 for v in value)):
            return f'{name}={value!r}: needs a list of 3 finite numbers ({spec.description})'
        if name == 'friction_direction' and not any(value):
            return f'{name} must be non-zero'
    if spec.choices and value not in spec.choices:
        return f'{name}={value!r}; allowed: {list(spec.choices)}'
    if spec.low is not None and not (spec.low <= value <= spec.high):
        return f'{name}={value!r} outside [{spec.low:g}, {spec.high:g}]'
    return None


def descriptor(spec: ParamSpec):
    """rcl_interfaces/ParameterDescriptor of a spec (imported here: ROS only when asked)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                            dynamic_typing=isinstance(spec.default, float))
    if spec.choices:
        d.additional_constraints = f'one of {list(spec.choices)}'
    if spec.low is not None and spec.high is not None and isinstance(spec.default, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                     to_value=float(spec.high))]
    elif spec.low is not None and spec.high is not None and isinstance(spec.default, int):
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    return d
