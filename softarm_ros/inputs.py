# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The one input path of the node and the replay, without ROS.

Parameter values (the node's parameters, or its YAML file read by :func:`load_params`)
become an :class:`InputConfig`: the estimator :class:`~softarm_ros.estimator_core.Settings`,
the configured loads, and the rules that turn messages into model inputs (pressure scale,
gauge offset, wrench frames).  :class:`InputStage` applies those rules to a message and
hands the result to an :class:`~softarm_ros.estimator_core.EstimatorCore`.  The node calls
it from its callbacks with the ROS clock; the replay calls it for every logged message with
the log time.  So a log replays exactly as the node would have run on it.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import softarm_model as sm
from softarm_model.yamlio import load_yaml

from . import conversions as cv
from .estimator_core import EstimatorCore, Settings
from .frames import ArmFrames, arm_frames
from .parameters import BY_NAME, SPECS, check

__all__ = ['defaults', 'coerce', 'load_params', 'InputConfig', 'InputStage']

NODE_NAME = 'softarm_estimator'
#: Parameters that rclpy handles for every node (QoS overrides, sim time): accepted in a
#: parameter file and left to ROS.
ROS_LEVEL = ('qos_overrides', 'use_sim_time')


def defaults() -> dict:
    """Every parameter at its default value."""
    return {s.name: s.default for s in SPECS}


def coerce(name: str, value, spec=None):
    """An int given for a float parameter is that float (``-p max_rate_hz:=100``); by
    ``spec`` (default: the estimator's parameter of that name)."""
    spec = spec if spec is not None else BY_NAME.get(name)
    if (spec is not None and isinstance(spec.default, float) and isinstance(value, int)
            and not isinstance(value, bool)):
        return float(value)
    return value


def load_params(path, node: str = NODE_NAME) -> dict:
    """The node's parameter values from a ROS 2 parameter file (defaults for the rest).

    Blocks keyed ``/**``, ``<node>``, ``/**/<node>`` or ``/<namespace>/<node>`` apply, in
    file order, as ``--params-file`` applies them.  Unknown names and bad values raise
    :class:`softarm_model.ConfigError` naming the file and the key.
    """
    path = Path(path)
    data = load_yaml(path, what='parameter file')
    if not isinstance(data, Mapping):
        raise sm.ConfigError(f'expected a mapping of node names to {{ros__parameters: ...}}, '
                             f'got {type(data).__name__}', source=str(path))
    values, used = defaults(), False
    for key, block in data.items():
        name = str(key).rstrip('/').rsplit('/', 1)[-1]
        if name not in ('**', node):
            continue
        if not isinstance(block, Mapping) or not isinstance(block.get('ros__parameters'),
                                                             Mapping):
            raise sm.ConfigError('expected {ros__parameters: {name: value, ...}}',
                                 source=str(path), key=str(key))
        used = True
        for k, v in block['ros__parameters'].items():
            if k in ROS_LEVEL:
                continue                     # read by rclpy itself, not by this node's code
            if k not in BY_NAME:
                raise sm.ConfigError(f'unknown parameter {k!r}; allowed: {sorted(BY_NAME)}',
                                     source=str(path), key=f'{key}.ros__parameters.{k}')
            v = coerce(k, v)
            why = check(k, v)
            if why is None and type(v) is not type(BY_NAME[k].default):
                why = (f'{k}={v!r}: expects a {type(BY_NAME[k].default).__name__} '
                       f'({BY_NAME[k].description})')
            if why:
                raise sm.ConfigError(why, source=str(path), key=f'{key}.ros__parameters.{k}')
            values[k] = v
    if not used:
        raise sm.ConfigError(f'no block for node {node!r}: expected a key /**, {node} or '
                             f'/<namespace>/{node}; found {list(data)}', source=str(path))
    return values


def _settings(v: Mapping, check_branch: bool) -> Settings:
    return Settings(steps=int(v['steps']), tolerance=float(v['tolerance']),
                    pressure_resolution_pa=float(v['pressure_resolution']),
                    pressure_tolerance_pa=float(v['pressure_tolerance']),
                    load_timeout_s=float(v['load_timeout']),
                    channel_timeout_s=float(v['channel_timeout']),
                    stale_timeout_s=float(v['stale_timeout']),
                    fault_hold_s=float(v['fault_hold']), check_branch=check_branch,
                    pressure_variance_pa2=float(v['pressure_variance']))


def _scene(v: Mapping) -> sm.Loads:
    g = [float(x) for x in v['gravity']]
    cables = ((sm.Cable(float(v['cable_tension']), v['cable_anchor']),)
              if v['cable_tension'] > 0 else ())
    fric = (sm.Friction(float(v['friction_mu']), v['friction_direction'])
            if v['friction_mu'] > 0 else None)
    return sm.Loads(gravity=g if any(g) else None, cables=cables, friction=fric)


@dataclass(frozen=True)
class InputConfig:
    """How inputs become model inputs: settings, configured loads, conversion rules.

    ``scale`` multiplies readings to Pa and ``offset_pa`` is then subtracted (the ambient
    pressure included for absolute sensors); a wrench in ``tip_frame`` is a follower load,
    one in ``base_frame`` (or with an empty frame_id) a fixed-direction load, any other
    frame is rejected.
    """

    settings: Settings = field(default_factory=Settings)
    scene: sm.Loads = field(default_factory=sm.Loads)
    scale: float = 1.0
    offset_pa: float = 0.0
    base_frame: str = 'softarm_base'            # softarm_ros.frames (from_values)
    tip_frame: str = 'softarm_tip'
    frames: ArmFrames = field(default_factory=arm_frames, compare=False)
    values: Mapping = field(default_factory=defaults, compare=False, repr=False)
    source: str | None = field(default=None, compare=False)   # the parameter file

    @classmethod
    def from_values(cls, values: Mapping, *, scene: sm.Loads | None = None,
                    check_branch: bool = False, source: str | None = None,
                    namespace: str = '') -> InputConfig:
        """From parameter values (missing ones at their defaults); ``scene`` replaces the
        parameters' loads (gravity, cable, friction) when given.  ``source``: the parameter
        file they come from (then the log's pressure topics must match its input_mode).
        ``namespace``: the node's (the frames' prefix without ``tf_prefix``)."""
        v = defaults()
        v.update({k: coerce(k, x) for k, x in values.items()})
        bad = [why for k, x in v.items() if (why := check(k, x))]
        if bad:
            raise sm.ConfigError('; '.join(bad), source='parameters')
        frames = arm_frames(v['tf_prefix'], namespace, v['base_frame'], v['tip_frame'])
        return cls(settings=_settings(v, check_branch or v['check_branch']),
                   scene=_scene(v) if scene is None else scene,
                   scale=float(v['pressure_scale']),
                   offset_pa=cv.gauge_offset(v['pressure_reference'],
                                             v['ambient_pressure'], v['pressure_offset']),
                   base_frame=frames.base, tip_frame=frames.tip, frames=frames, values=v,
                   source=source)

    @classmethod
    def from_file(cls, path, *, scene: sm.Loads | None = None,
                  check_branch: bool = False) -> InputConfig:
        """From the node's parameter file (:func:`load_params`)."""
        return cls.from_values(load_params(path), scene=scene, check_branch=check_branch,
                               source=str(path))


class InputStage:
    """Messages -> :class:`EstimatorCore` by the rules of an :class:`InputConfig`, then the
    arm's channel calibration (``arm.calibration``: gain, offset and the lag filter, per
    channel, at the input's stamp).

    Each method returns why the input was not used, or None.  ``measured`` holds the
    latest reading per channel [Pa] before the calibration (what a calibration is fitted
    to).
    """

    def __init__(self, core: EstimatorCore, config: InputConfig, calibration=None):
        from softarm_model.calibration import LagFilter
        self.core, self.config = core, config
        cal = calibration if calibration is not None else getattr(core.arm, 'calibration',
                                                                  None)
        self.calibrate = LagFilter(cal, core.arm.channels) if cal is not None else None
        self.measured = np.full(core.n, np.nan)

    def describe(self, arm_file: str = '') -> dict:
        """What is applied to each reading, in words: ``pressure_conversion`` (the input
        conversion, the same for every channel) and ``calibration`` (``none``, or the arm
        file's ``calibration:`` block per channel: gain, offset, lags).  The node logs them
        at configure and reports them in /diagnostics."""
        c = self.config
        conversion = (f'gauge [Pa] = {c.scale:g} x reading - {c.offset_pa:g} Pa '
                      f'({c.values["pressure_reference"]} input)')
        if self.calibrate is None:
            return {'pressure_conversion': conversion, 'calibration': 'none'}
        parts = []
        for name, ch in zip(self.core.arm.channels, self.calibrate.cal):
            if (ch.gain, ch.offset_pa, ch.lag_rise_s, ch.lag_fall_s) == (1.0, 0.0, 0.0, 0.0):
                parts.append(f'{name}: identity')
                continue
            lag = (f'lag(p; rise {ch.lag_rise_s:g} s, fall {ch.lag_fall_s:g} s)'
                   if ch.lag_rise_s or ch.lag_fall_s else 'p')
            parts.append(f'{name}: max(0, {ch.gain:g} x {lag} {ch.offset_pa:+g} Pa)')
        where = f' (from {arm_file})' if arm_file else ''
        return {'pressure_conversion': conversion,
                'calibration': 'model pressure = ' + '; '.join(parts) + where}

    def channel(self, index: int, msg, now_ns: int) -> str | None:
        """sensor_msgs/FluidPressure of channel ``index`` (stamp 0: the receive time)."""
        c = self.config
        p = cv.pressure_of(msg, c.offset_pa, c.scale)
        var = float(getattr(msg, 'variance', 0.0)) * c.scale ** 2      # Pa^2
        stamp = cv.input_stamp(msg.header.stamp, now_ns)
        self.measured[index] = p
        if self.calibrate is not None:
            gain = self.calibrate.cal[index].gain
            p, var = self.calibrate(index, stamp / 1e9, p), var * gain ** 2
        return self.core.submit_channel(index, p, stamp, now_ns, var)

    def array(self, msg, now_ns: int) -> str | None:
        """Float{32,64}MultiArray of every channel; it has no header: stamped ``now_ns``."""
        c = self.config
        p = cv.pressures_of_array(msg, c.scale, c.offset_pa)
        if p.shape == self.measured.shape:
            self.measured[:] = p
            if self.calibrate is not None:
                p = np.array([self.calibrate(k, now_ns / 1e9, v) for k, v in enumerate(p)])
        return self.core.submit_pressures(p, now_ns, now_ns)

    def wrench(self, msg, now_ns: int) -> str | None:
        """geometry_msgs/WrenchStamped in the base frame (or the base plate's, or none: a
        dead load) or the tip frame (a follower load)."""
        c = self.config
        frame = msg.header.frame_id
        if frame not in (c.base_frame, c.tip_frame, c.frames.plate(0), ''):
            return self.core.report_bad(
                f'unknown wrench frame {frame!r}; use {c.base_frame!r} (or '
                f'{c.frames.plate(0)!r}: base axes) or {c.tip_frame!r} (tip axes)')
        force, torque = cv.wrench_of(msg)
        return self.core.submit_wrench(force, torque, frame == c.tip_frame, now_ns)


def finite_reading(msg) -> bool:
    """True when a pressure message (FluidPressure or MultiArray) holds finite numbers."""
    if hasattr(msg, 'fluid_pressure'):
        return math.isfinite(msg.fluid_pressure)
    return bool(np.isfinite(np.asarray(msg.data, float)).all())
