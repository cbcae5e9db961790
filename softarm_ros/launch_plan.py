# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""What ``launch/softarm_estimator.launch.py`` starts, from its arguments.

Pure (no ``launch`` import), so that it is tested without ROS as launch_ros tests its
helpers; the launch file only declares the arguments and calls :func:`plan`.

* ``params_file``: the estimator's parameter file (the shipped one by default); its
  ``arm_config`` is kept unless ``arm`` is given.
* ``arm``: an arm YAML path or a bundled arm name; empty: the file's ``arm_config``.
* ``namespace``, ``use_sim_time`` (``true`` | ``false``), ``log_level`` (:data:`LOG_LEVELS`).
* ``parent_frame``: where it is set, a static transform publisher attaches the arm's base
  frame (:mod:`softarm_ros.frames`) to it at ``base_x``, ``base_y``, ``base_z`` [m] and
  ``base_roll``, ``base_pitch``, ``base_yaw`` [rad] (fixed axes x, y, z).
* ``rviz`` and ``with_inverse`` (``true`` | ``false``): also start RViz, and the inverse node
  with the same parameter file.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import softarm_model as sm

from .frames import arm_frames
from .inputs import load_params
from .parameters import INVERSE_SHARED

__all__ = ['ARGUMENTS', 'LOG_LEVELS', 'LaunchPlan', 'plan']

LOG_LEVELS = ('debug', 'info', 'warn', 'error', 'fatal')
_BOOL = ('true', 'false')
_POSE = ('base_x', 'base_y', 'base_z', 'base_roll', 'base_pitch', 'base_yaw')

#: name -> (default, description); the launch file declares exactly these
#: (``params_file``'s default, the shipped file, is filled in by the launch file).
ARGUMENTS = {
    'params_file': ('', 'parameter file of softarm_estimator (default: the shipped one)'),
    'arm': ('', "arm YAML file or bundled arm name; empty: the parameter file's arm_config"),
    'namespace': ('', 'namespace of the nodes and their topics (and the frame prefix)'),
    'use_sim_time': ('false', 'take time from /clock (a log played with softarm-play --clock)'),
    'log_level': ('info', f'log level, one of {list(LOG_LEVELS)}'),
    'parent_frame': ('', 'robot frame the arm base is mounted on (empty: no static '
                         'transform)'),
    **{k: ('0.0', f'{k[5:]} of the base in parent_frame '
                  f'[{"m" if k[5:] in "xyz" else "rad"}]') for k in _POSE},
    'rviz': ('false', 'also start RViz with the softarm view'),
    'with_inverse': ('false', 'also start softarm_inverse with the same parameter file'),
}


@dataclass(frozen=True)
class LaunchPlan:
    """The nodes to start: the estimator's parameters (the file, then the overrides), its
    ROS arguments, the static transform publisher's arguments (None: none), whether RViz
    and the inverse node start, and the namespace."""

    params_file: str
    overrides: dict
    ros_arguments: tuple
    static_transform: tuple | None
    rviz: bool
    with_inverse: bool
    namespace: str
    base_frame: str
    inverse_shared: dict | None = None  # the estimator's shared values, where the file names
                                   # the estimator alone (the inverse node would get none)


def _flag(args: Mapping, name: str) -> bool:
    v = str(args.get(name, ARGUMENTS[name][0])).strip().lower()
    if v not in _BOOL:
        raise sm.ConfigError(f'{name}:={v!r}; allowed: {list(_BOOL)}', source='launch arguments')
    return v == 'true'


def _number(args: Mapping, name: str) -> float:
    raw = str(args.get(name, ARGUMENTS[name][0])).strip()
    try:
        v = float(raw)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise sm.ConfigError(f'{name}:={raw!r}: expects a finite number '
                             f'({ARGUMENTS[name][1]})', source='launch arguments')
    return v


def plan(args: Mapping[str, str], default_params: str = '') -> LaunchPlan:
    """The launch from its argument values (strings, as launch gives them); raises
    :class:`~softarm_model.ConfigError` naming the argument and its allowed values."""
    unknown = sorted(set(args) - set(ARGUMENTS))
    if unknown:
        raise sm.ConfigError(f'unknown launch arguments {unknown}; allowed: '
                             f'{sorted(ARGUMENTS)}', source='launch arguments')
    params = str(args.get('params_file') or default_params)
    if not params or not Path(params).is_file():
        raise sm.ConfigError(f'params_file:={params!r}: no such file', source='launch '
                             'arguments')
    values = load_params(params)          # the blocks the node applies, validated as it does
    level = str(args.get('log_level', 'info')).strip().lower()
    if level not in LOG_LEVELS:
        raise sm.ConfigError(f'log_level:={level!r}; allowed: {list(LOG_LEVELS)}',
                             source='launch arguments')
    overrides: dict[str, object] = {'use_sim_time': _flag(args, 'use_sim_time')}
    arm = str(args.get('arm', '')).strip()
    if arm:
        overrides['arm_config'] = arm
    namespace = str(args.get('namespace', '')).strip()
    frames = arm_frames(str(values.get('tf_prefix') or ''), namespace,
                        str(values.get('base_frame') or ''))
    parent = str(args.get('parent_frame', '')).strip()
    pose = [_number(args, k) for k in _POSE]
    static = None
    if parent:
        if parent == frames.base:
            raise sm.ConfigError(f'parent_frame:={parent!r} is the arm base frame itself',
                                 source='launch arguments')
        static = tuple(a for k, v in zip(('x', 'y', 'z', 'roll', 'pitch', 'yaw'), pose)
                       for a in (f'--{k}', repr(v))) + (
            '--frame-id', parent, '--child-frame-id', frames.base)
    shared = {}
    if _flag(args, 'with_inverse') and not _applies(params, 'softarm_inverse'):
        shared = {k: values[k] for k in INVERSE_SHARED}
    return LaunchPlan(params, overrides, ('--log-level', level), static, _flag(args, 'rviz'),
                      _flag(args, 'with_inverse'), namespace, frames.base, shared)


def _applies(params_file: str, node: str) -> bool:
    """Whether a block of the parameter file applies to ``node`` (``/**``, ``<node>``,
    ``/**/<node>`` or ``/<namespace>/<node>``, as ``--params-file`` matches them)."""
    from softarm_model.yamlio import load_yaml
    data = load_yaml(Path(params_file), what='parameter file') or {}
    return any(str(k).rstrip('/').rsplit('/', 1)[-1] in ('**', node) for k in data)
