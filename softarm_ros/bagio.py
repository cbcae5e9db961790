# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""rosbag2 logs in and out with ``rosbags`` (MCAP or sqlite3 directories, bare .mcap files).

Messages are built as rosbags dataclasses from the Jazzy typestore, so neither writing nor
reading needs rclpy.  Stamps stay int nanoseconds.
"""
from __future__ import annotations

import json
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

__all__ = ['TYPESTORE', 'BagWriter', 'open_reader', 'custom_metadata', 'message_count',
           'mcap_file']

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_T = TYPESTORE.types


def _time(ns: int):
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return _T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec)


def _header(ns: int, frame: str):
    return _T['std_msgs/msg/Header'](stamp=_time(ns), frame_id=frame)


def _pose(row):
    g = _T
    return g['geometry_msgs/msg/Pose'](
        position=g['geometry_msgs/msg/Point'](x=float(row[0]), y=float(row[1]), z=float(row[2])),
        orientation=g['geometry_msgs/msg/Quaternion'](x=float(row[3]), y=float(row[4]),
                                                      z=float(row[5]), w=float(row[6])))


_ZERO = {'string': '', 'bool': False, 'float32': 0.0, 'float64': 0.0}


def blank(msgtype: str, **values):
    """A rosbags message of ``msgtype`` with every field zero (empty strings and
    sequences, zero arrays), then ``values``: what an rclpy message class gives with no
    arguments, so that the fillers of :mod:`softarm_ros.conversions` serve both."""
    import numpy as np
    from rosbags.interfaces import Nodetype

    def numeric(sub) -> bool:          # numpy arrays in rosbags: numbers, not str / bool
        return sub[0] == Nodetype.BASE and sub[1][0] not in ('string', 'bool')

    def dtype(sub):
        return np.uint8 if sub[1][0] in ('byte', 'char') else np.dtype(sub[1][0])

    def zero(node):
        kind, detail = node
        if kind == Nodetype.BASE:
            return _ZERO.get(detail[0], 0)
        if kind == Nodetype.NAME:
            return blank(detail)
        sub, n = detail
        if kind == Nodetype.ARRAY:
            return np.zeros(n, dtype(sub)) if numeric(sub) else [zero(sub) for _ in range(n)]
        return np.zeros(0, dtype(sub)) if numeric(sub) else []      # a sequence
    fields = {name: zero(node) for name, node in TYPESTORE.fielddefs[msgtype][1]}
    fields.update(values)
    return _T[msgtype](**fields)


class BagWriter:
    """Write a rosbag2 directory; one connection per topic, created on first use."""

    def __init__(self, path: Path, storage: str = 'mcap'):
        plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
        self._w = Writer(Path(path), version=9, storage_plugin=plugin)
        self._conns: dict = {}

    def __enter__(self):
        self._w.open()
        return self

    def __exit__(self, *exc):
        self._w.close()

    def metadata(self, meta: dict):
        """Store ``meta`` in the bag's custom_data (key ``softarm``, JSON)."""
        self._w.set_custom_data('softarm', json.dumps(meta))

    def write(self, topic: str, stamp_ns: int, msg):
        """Serialize and write a rosbags message object."""
        kind = msg.__msgtype__
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._conns[topic] = self._w.add_connection(topic, kind, typestore=TYPESTORE)
        self._w.write(conn, int(stamp_ns), TYPESTORE.serialize_cdr(msg, kind))

    def write_raw(self, topic: str, msgtype: str, stamp_ns: int, raw: bytes):
        """Copy an already serialized message."""
        conn = self._conns.get(topic)
        if conn is None:
            conn = self._conns[topic] = self._w.add_connection(topic, msgtype,
                                                               typestore=TYPESTORE)
        self._w.write(conn, int(stamp_ns), raw)

    def fluid_pressure(self, topic, stamp_ns, pa, frame=''):
        self.write(topic, stamp_ns, _T['sensor_msgs/msg/FluidPressure'](
            header=_header(stamp_ns, frame), fluid_pressure=float(pa), variance=0.0))

    def pressure_array(self, topic, stamp_ns, values):
        import numpy as np
        g = _T
        layout = g['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0)
        self.write(topic, stamp_ns, g['std_msgs/msg/Float64MultiArray'](
            layout=layout, data=np.asarray(values, dtype=np.float64)))

    def wrench(self, topic, stamp_ns, frame, force, torque):
        g = _T
        v = g['geometry_msgs/msg/Vector3']
        self.write(topic, stamp_ns, g['geometry_msgs/msg/WrenchStamped'](
            header=_header(stamp_ns, frame),
            wrench=g['geometry_msgs/msg/Wrench'](force=v(x=float(force[0]), y=float(force[1]),
                                                         z=float(force[2])),
                                                 torque=v(x=float(torque[0]),
                                                          y=float(torque[1]),
                                                          z=float(torque[2])))))

    def imu(self, topic, stamp_ns, frame, accel, accel_variance):
        """sensor_msgs/Imu with its linear acceleration [m/s^2] alone (orientation and
        angular velocity marked unknown: covariance[0] = -1, the message's convention)."""
        import numpy as np
        g = _T
        v = g['geometry_msgs/msg/Vector3']
        unknown = np.zeros(9)
        unknown[0] = -1.0
        self.write(topic, stamp_ns, blank(
            'sensor_msgs/msg/Imu', header=_header(stamp_ns, frame),
            orientation_covariance=unknown.copy(), angular_velocity_covariance=unknown.copy(),
            linear_acceleration=v(x=float(accel[0]), y=float(accel[1]), z=float(accel[2])),
            linear_acceleration_covariance=np.eye(3).ravel() * float(accel_variance)))

    def pose_stamped(self, topic, stamp_ns, frame, row):
        self.write(topic, stamp_ns, _T['geometry_msgs/msg/PoseStamped'](
            header=_header(stamp_ns, frame), pose=_pose(row)))

    def pose_array(self, topic, stamp_ns, frame, rows):
        self.write(topic, stamp_ns, _T['geometry_msgs/msg/PoseArray'](
            header=_header(stamp_ns, frame), poses=[_pose(r) for r in rows]))

    def point(self, topic, stamp_ns, frame, xyz):
        g = _T
        self.write(topic, stamp_ns, g['geometry_msgs/msg/PointStamped'](
            header=_header(stamp_ns, frame),
            point=g['geometry_msgs/msg/Point'](x=float(xyz[0]), y=float(xyz[1]),
                                               z=float(xyz[2]))))

    def tf(self, topic, stamp_ns, frames):
        """tf2_msgs/TFMessage of ``frames``: (parent, child, pose row x y z qx qy qz qw)."""
        g = _T
        v, q = g['geometry_msgs/msg/Vector3'], g['geometry_msgs/msg/Quaternion']
        self.write(topic, stamp_ns, g['tf2_msgs/msg/TFMessage'](transforms=[
            g['geometry_msgs/msg/TransformStamped'](
                header=_header(stamp_ns, parent), child_frame_id=child,
                transform=g['geometry_msgs/msg/Transform'](
                    translation=v(x=float(r[0]), y=float(r[1]), z=float(r[2])),
                    rotation=q(x=float(r[3]), y=float(r[4]), z=float(r[5]), w=float(r[6]))))
            for parent, child, r in frames]))


def open_reader(path: Path) -> AnyReader:
    """An (unopened) AnyReader for a rosbag2 directory or a bare .mcap file."""
    return AnyReader([Path(path)], default_typestore=TYPESTORE)


def custom_metadata(path: Path) -> dict:
    """The ``softarm`` custom_data of a rosbag2 directory ({} if absent)."""
    import yaml
    meta = Path(path) / 'metadata.yaml'
    if not meta.is_file():
        return {}
    try:
        info = (yaml.safe_load(meta.read_text()) or {}).get('rosbag2_bagfile_information', {})
        raw = (info.get('custom_data') or {}).get('softarm')
        return json.loads(raw) if raw else {}
    except (OSError, AttributeError, ValueError, yaml.YAMLError):
        return {}                          # unreadable metadata: the log is still replayed


def message_count(path: Path) -> int | None:
    """The message count a rosbag2 directory's metadata.yaml records (None if unknown)."""
    import yaml
    meta = Path(path) / 'metadata.yaml'
    try:
        info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
        return int(info['message_count'])
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return None


def mcap_file(path: Path):
    """The MCAP file of a bare .mcap path or of a rosbag2 directory holding one, else None."""
    path = Path(path)
    if path.is_file() and path.suffix == '.mcap':
        return path
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        return files[0] if len(files) == 1 else None
    return None
