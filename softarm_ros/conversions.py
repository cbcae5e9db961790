# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Message <-> model data, in one place: the node and the replay share these, so online and
offline answers are the same by construction.  Stamps are int nanoseconds in between.

Message classes are passed in or imported lazily so that the replay can use rosbags'
message objects (same field names) without rclpy.
"""
from __future__ import annotations

import numpy as np

import softarm_model as sm

__all__ = ['stamp_to_ns', 'fill_stamp', 'pressure_of', 'pressures_of_array', 'wrench_of',
           'fill_pose_array', 'fill_pose_covariance', 'fill_point', 'fill_wrench', 'fill_path',
           'fill_markers', 'REGION_COLORS']

#: RGBA per force region (Appendix A): compression blue, tension red, passive grey.
REGION_COLORS = {
    'C': (0.2, 0.4, 1.0, 1.0), 'E': (0.7, 0.7, 0.7, 1.0), 'AR': (1.0, 0.2, 0.2, 1.0),
    'PE': (1.0, 0.6, 0.1, 1.0), 'PC-A': (0.3, 0.8, 1.0, 1.0), 'PC-B': (0.5, 0.2, 0.9, 1.0),
    'linear': (0.3, 0.9, 0.3, 1.0), '': (0.5, 0.5, 0.5, 0.3),
}


def stamp_to_ns(stamp) -> int:
    """builtin_interfaces/Time -> int nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def fill_stamp(stamp, ns: int):
    """Write int nanoseconds into a builtin_interfaces/Time in place."""
    stamp.sec, stamp.nanosec = divmod(int(ns), 1_000_000_000)
    return stamp


def pressure_of(msg, offset_pa: float = 0.0, scale: float = 1.0) -> float:
    """sensor_msgs/FluidPressure -> gauge pressure [Pa] (``scale * value - offset``)."""
    return float(msg.fluid_pressure) * scale - offset_pa


def pressures_of_array(msg, scale: float = 1.0, offset_pa: float = 0.0) -> np.ndarray:
    """std_msgs/Float{32,64}MultiArray -> gauge pressures [Pa] in channel order."""
    return np.asarray(msg.data, float) * scale - offset_pa


def gauge_offset(reference: str, ambient_pa: float, offset_pa: float) -> float:
    """Pa to subtract from scaled readings: ``offset_pa``, plus the ambient pressure when the
    sensors report absolute pressure (FluidPressure is absolute by its definition)."""
    return float(offset_pa) + (float(ambient_pa) if reference == 'absolute' else 0.0)


def input_stamp(stamp, now_ns: int) -> int:
    """The input's header stamp [ns], or the receive time when a publisher left it zero."""
    ns = stamp_to_ns(stamp)
    return ns if ns > 0 else int(now_ns)


def wrench_of(msg) -> tuple[np.ndarray, np.ndarray]:
    """geometry_msgs/WrenchStamped -> (force [N], torque [N m])."""
    f, t = msg.wrench.force, msg.wrench.torque
    return np.array([f.x, f.y, f.z], float), np.array([t.x, t.y, t.z], float)


def _set_pose(pose, row):
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in row[:3])
    o = pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in row[3:])


def fill_pose_array(msg, state: sm.ArmState, frame_id: str, stamp_ns: int, pose_cls):
    """geometry_msgs/PoseArray of the plate poses, base plate first."""
    msg.header.frame_id = frame_id
    fill_stamp(msg.header.stamp, stamp_ns)
    poses = []
    for row in state.plate_poses:
        p = pose_cls()
        _set_pose(p, row)
        poses.append(p)
    msg.poses = poses
    return msg


def fill_pose_covariance(msg, state: sm.ArmState, covariance, frame_id: str, stamp_ns: int):
    """geometry_msgs/PoseWithCovarianceStamped of the tip plate: its pose and the 6 x 6
    covariance (x, y, z [m^2], then the rotation vector about x, y, z [rad^2], row-major,
    as robot_localization reads it)."""
    msg.header.frame_id = frame_id
    fill_stamp(msg.header.stamp, stamp_ns)
    _set_pose(msg.pose.pose, state.plate_poses[-1])
    cov = np.asarray(covariance, float)
    if cov.shape != (6, 6) or not np.all(np.isfinite(cov)):
        raise ValueError(f'a pose covariance must be a finite 6 x 6 matrix, got {cov.shape}')
    msg.pose.covariance[:] = cov.ravel()            # a 36-float array in rclpy and rosbags
    return msg


def fill_wrench(msg, force, torque, frame_id: str, stamp_ns: int):
    """geometry_msgs/WrenchStamped of a force [N] and torque [N m]."""
    msg.header.frame_id = frame_id
    fill_stamp(msg.header.stamp, stamp_ns)
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in force)
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = (float(v) for v in torque)
    return msg


def fill_point(msg, point, frame_id: str, stamp_ns: int):
    """geometry_msgs/PointStamped of a point [m]."""
    msg.header.frame_id = frame_id
    fill_stamp(msg.header.stamp, stamp_ns)
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in point)
    return msg


def fill_path(msg, state: sm.ArmState, frame_id: str, stamp_ns: int, pose_stamped_cls):
    """nav_msgs/Path of the dense base curve with the cross-section orientations."""
    msg.header.frame_id = frame_id
    fill_stamp(msg.header.stamp, stamp_ns)
    quats = sm.kinematics.rotation_to_quaternion(state.rotations)
    poses = []
    for pos, q in zip(state.backbone, quats):
        ps = pose_stamped_cls()
        ps.header = msg.header
        _set_pose(ps.pose, np.concatenate([pos, q]))
        poses.append(ps)
    msg.poses = poses
    return msg


MARKER_LIFETIME_S = 1.0     # markers vanish from RViz this long after the last estimate


def fill_markers(msg, state: sm.ArmState, arm: sm.Arm, frame_id: str, stamp_ns: int,
                 marker_cls, point_cls, color_cls):
    """visualization_msgs/MarkerArray: plates (discs), backbone, actuators coloured by region.

    Each marker lives :data:`MARKER_LIFETIME_S`, so a stale shape does not stay on screen
    once estimates stop (no input, or no equilibrium)."""
    markers = []

    def new(kind, mid, ns):
        m = marker_cls()
        m.header.frame_id = frame_id
        fill_stamp(m.header.stamp, stamp_ns)
        m.ns, m.id, m.type, m.action = ns, mid, kind, 0
        m.pose.orientation.w = 1.0
        m.lifetime.sec, m.lifetime.nanosec = int(MARKER_LIFETIME_S), int(
            (MARKER_LIFETIME_S % 1) * 1e9)
        return m
    radius = max(max(np.hypot(a.x, a.y) for a in s.actuators) for s in arm.segments)
    for i, row in enumerate(state.plate_poses):
        m = new(3, i, 'plates')                          # CYLINDER
        _set_pose(m.pose, row)
        m.scale.x = m.scale.y = 2.4 * radius
        m.scale.z = 0.003
        m.color = color_cls(r=0.8, g=0.8, b=0.8, a=0.8)
        markers.append(m)
    line = new(4, 0, 'backbone')                         # LINE_STRIP
    line.scale.x = 0.002
    line.color = color_cls(r=1.0, g=1.0, b=1.0, a=1.0)
    line.points = [point_cls(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                   for p in state.backbone]
    markers.append(line)
    offsets = [(a.x, a.y) for s in arm.segments for a in s.actuators]
    names = state.region_names
    for i, (ax, ay) in enumerate(offsets):
        m = new(4, i, 'actuators')
        m.scale.x = 0.004
        on = state.actuator_mask[:, i]
        pts = state.backbone + state.rotations @ np.array([ax, ay, 0.0])
        m.points = [point_cls(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in pts[on]]
        m.colors = [color_cls(**dict(zip('rgba', REGION_COLORS[str(r)])))
                    for r in names[on, i]]
        m.color = color_cls(r=1.0, g=1.0, b=1.0, a=1.0)
        markers.append(m)
    msg.markers = markers
    return msg


def plate_frames(state, frames, first: int = 0) -> list:
    """(child frame, pose row x y z qx qy qz qw) of the plates from ``first`` on and the
    tip, in the base frame, named by ``frames`` (:class:`~softarm_ros.frames.ArmFrames`).
    ``state`` is an :class:`~softarm_model.ArmState` or its ``plate_poses`` (n, 7)."""
    poses = np.asarray(getattr(state, 'plate_poses', state))
    rows = [(frames.plate(k), poses[k]) for k in range(first, len(poses))]
    return rows + [(frames.tip, poses[-1])]


def fill_transforms(state: sm.ArmState, frames, stamp_ns: int, transform_cls,
                    first: int = 1) -> list:
    """geometry_msgs/TransformStamped of :func:`plate_frames` (from plate ``first``: plate 0
    is fixed, on /tf_static), children of ``frames.base``."""
    parent = frames.base
    out = []
    for child, row in plate_frames(state, frames, first):
        t = transform_cls()
        fill_stamp(t.header.stamp, stamp_ns)
        t.header.frame_id, t.child_frame_id = parent, child
        tr, q = t.transform.translation, t.transform.rotation
        tr.x, tr.y, tr.z = (float(v) for v in row[:3])
        q.x, q.y, q.z, q.w = (float(v) for v in row[3:])
        out.append(t)
    return out

