# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The arm's frame names, by one rule (pure: no ROS import).

``<prefix>base`` (the base plate, parent of the rest), ``<prefix>plate_<k>`` (k = 0 is the
base plate itself, on ``/tf_static``) and ``<prefix>tip``.  The prefix is ``tf_prefix``
verbatim where it is set (``'left_'``, ``'arm1/'``), else the node's namespace with a
slash (``/lab/arm1`` -> ``'lab/arm1/'``), else ``'softarm_'``: ``softarm_base``,
``softarm_plate_1``, ``softarm_tip``.  The ``base_frame`` and ``tip_frame`` parameters are
those names unless set to others.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ['ArmFrames', 'DEFAULT_PREFIX', 'arm_frames', 'frame_prefix']

DEFAULT_PREFIX = 'softarm_'


def frame_prefix(tf_prefix: str = '', namespace: str = '') -> str:
    """The prefix of every frame of the arm (module docstring)."""
    if tf_prefix:
        return tf_prefix.lstrip('/')
    ns = namespace.strip('/')
    return f'{ns}/' if ns else DEFAULT_PREFIX


@dataclass(frozen=True)
class ArmFrames:
    """The frames of one arm: ``base`` (every output's frame_id), ``tip`` (a wrench stamped
    in it is a follower load) and the plates by :meth:`plate`."""

    prefix: str
    base: str
    tip: str

    def plate(self, k: int) -> str:
        """``<prefix>plate_<k>`` (k = 0: the base plate)."""
        return f'{self.prefix}plate_{int(k)}'


def arm_frames(tf_prefix: str = '', namespace: str = '', base_frame: str = '',
               tip_frame: str = '') -> ArmFrames:
    """The frames by the rule, with ``base_frame`` / ``tip_frame`` where they are set."""
    pre = frame_prefix(tf_prefix, namespace)
    return ArmFrames(pre, base_frame or f'{pre}base', tip_frame or f'{pre}tip')
