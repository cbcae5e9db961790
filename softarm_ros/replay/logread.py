# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Read a validation log (schema in ``bags/README.md``) into aligned samples.

Every pressure and wrench message goes through the node's own input stage
(:class:`softarm_ros.inputs.InputStage`, clocked by the log time): the same scale, offset,
wrench-frame rules, range checks, channel timeout and load timeout.  Each measurement (a
plate PoseArray, or one PoseStamped per plate with the same stamp) is paired with the
newest input sample that stage queued no more than ``tolerance_s`` before it.  Bad logs
raise :class:`LogError` naming what is wrong; a truncated or corrupt file keeps everything
read before the damage and reports where it stopped.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import softarm_model as sm

from .. import bagio
from ..estimator_core import EstimatorCore, Sample
from ..inputs import InputConfig, InputStage, finite_reading

__all__ = ['LogError', 'TopicMap', 'Aligned', 'LogData', 'read_log']

PRESSURE = 'sensor_msgs/msg/FluidPressure'
ARRAYS = ('std_msgs/msg/Float64MultiArray', 'std_msgs/msg/Float32MultiArray')
WRENCH = 'geometry_msgs/msg/WrenchStamped'
POSE = 'geometry_msgs/msg/PoseStamped'
POSES = 'geometry_msgs/msg/PoseArray'
IMU = 'sensor_msgs/msg/Imu'
IMU_PREFIX = '/imu/plate_'      # an IMU on plate k: /imu/plate_<k> (the node's imu/plate_<k>)


class LogError(sm.SoftarmError, ValueError):
    """The log cannot be replayed; the message says what is missing or wrong."""


@dataclass(frozen=True)
class TopicMap:
    """Topic names of a log; ``bodies`` maps plate index -> PoseStamped topic.

    ``base_frame`` / ``tip_frame``, when set, replace the parameters' wrench frames.
    """

    pressure_prefix: str = '/pressure/'
    pressures: str = '/pressures'
    wrench: str = '/tip_wrench'
    plates: str = '/mocap/plates'
    bodies: tuple = ()
    base_frame: str | None = None
    tip_frame: str | None = None

    @classmethod
    def from_mapping(cls, data: Mapping, source: str = '<mapping>') -> TopicMap:
        allowed = {f for f in cls.__dataclass_fields__}
        for k in data:
            if k not in allowed:
                raise sm.ConfigError(f'unknown key {k!r}; allowed: {sorted(allowed)}',
                                     source=source, key=k)
        data = dict(data)
        for k, v in data.items():
            if k != 'bodies' and not isinstance(v, str):
                raise sm.ConfigError(f'must be a topic or frame name (a string), got {v!r}',
                                     source=source, key=k)
        if 'bodies' in data:
            bodies = data['bodies']
            if not isinstance(bodies, Mapping) or not all(
                    isinstance(k, int) and not isinstance(k, bool) and isinstance(v, str)
                    for k, v in bodies.items()):
                raise sm.ConfigError(f'must map plate index (an integer) -> PoseStamped topic, '
                                     f'e.g. {{0: /mocap/plate_0/pose}}; got {bodies!r}',
                                     source=source, key='bodies')
            data['bodies'] = tuple(sorted(bodies.items()))
        return cls(**data)


@dataclass(frozen=True)
class Aligned:
    """One measurement with the input sample in force at its time."""

    stamp_ns: int                 # measurement time (log time)
    sample: Sample                # what the node would solve: pressures [Pa], loads, stamp
    plates_world: np.ndarray      # (n_plates, 7) measured poses in the mocap frame
    #: plate -> (linear acceleration [m/s^2] in the plate's axes, its covariance [(m/s^2)^2]
    #: or None) of the newest ``/imu/plate_<k>`` reading within the tolerance
    imu: dict = field(default_factory=dict)

    @property
    def pressures(self) -> np.ndarray:
        """Gauge pressures [Pa] in channel order, after the input stage."""
        return self.sample.pressures

    @property
    def loads(self) -> sm.Loads:
        """Configured loads plus the logged wrench in force (load timeout applied)."""
        return self.sample.loads


@dataclass
class LogData:
    """Aligned samples plus what the reader noticed."""

    samples: list = field(default_factory=list)
    start_ns: int = 0
    end_ns: int = 0
    topics: dict = field(default_factory=dict)
    unaligned: int = 0
    incomplete_frames: int = 0
    clock_jumps: int = 0
    bad_pressures: int = 0        # non-finite pressure messages, skipped
    bad_frames: int = 0           # measurements with non-finite values or a zero quaternion
    bad_wrenches: int = 0         # non-finite or unknown-frame wrench messages, skipped
    rejected_pressures: int = 0   # outside [0, p_max] beyond the tolerance, skipped
    channel_faults: int = 0       # a silent (channel_timeout) or non-finite channel
    backward_stamps: int = 0      # pressure readings stamped before their channel's newest
    config: InputConfig | None = None
    series_t_ns: list = field(default_factory=list)   # every pressure message: log time
    series_pa: list = field(default_factory=list)     # and the measured vector [Pa] then
    sample_series: list = field(default_factory=list)  # per sample: its series row
    truncated: str | None = None
    metadata: dict = field(default_factory=dict)
    pressure_mode: str = 'per_channel'
    raw: list = field(default_factory=list)      # (topic, msgtype, stamp, bytes) for output


def _check_topics(present: dict, arm: sm.Arm, tm: TopicMap):
    per = {f'{tm.pressure_prefix}{c}': c for c in arm.channels}
    if all(t in present for t in per):
        mode = 'per_channel'
        for t in per:
            _expect(present, t, (PRESSURE,))
    elif tm.pressures in present:
        mode = 'array'
        _expect(present, tm.pressures, ARRAYS)
    else:
        missing = [t for t in per if t not in present]
        raise LogError(f'missing pressure topics: {missing} (or one array topic '
                       f'{tm.pressures!r}); the log has {sorted(present)}')
    n = arm.n_plates
    bodies = dict(tm.bodies) or {k: f'/mocap/plate_{k}/pose' for k in range(n)}
    bad = [k for k in bodies if not 0 <= k < n]
    if bad:
        raise LogError(f'body mapping names plates {bad}; arm {arm.name!r} has plates 0..{n - 1}')
    if tm.plates in present:
        _expect(present, tm.plates, (POSES,))
        layout = 'array'
    elif all(t in present for t in bodies.values()) and len(bodies) == n:
        for t in bodies.values():
            _expect(present, t, (POSE,))
        layout = 'bodies'
    else:
        missing = [t for t in bodies.values() if t not in present]
        mocap = sorted(t for t in present if 'mocap' in t or present[t] in (POSE, POSES))
        raise LogError(f'missing measurement topics: {missing or [tm.plates]} (unknown body '
                       f'names?); pose topics in the log: {mocap}')
    if tm.wrench in present:
        _expect(present, tm.wrench, (WRENCH,))
    return mode, layout, {v: k for k, v in bodies.items()}, per


def _expect(present, topic, kinds):
    if present[topic] not in kinds:
        raise LogError(f'topic {topic!r} has type {present[topic]}; expected {" or ".join(kinds)}')


def _pose_row(p) -> list:
    return [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
            p.orientation.z, p.orientation.w]


def _instant_order(reader, connections, rank):
    """(connection, log time, raw, message) in log order, except that the messages of one
    log time come in ``rank(topic)`` order (stable): a wrench stamped with a pressure
    cycle applies to that cycle, as every input stamped at or before a cycle must.  A read
    error is raised after the messages read before it."""
    group, err = [], None
    it = reader.messages(connections=connections)
    while True:
        try:
            conn, t, raw = next(it)
            msg = reader.deserialize(raw, conn.msgtype)
        except StopIteration:
            break
        except Exception as e:  # noqa: B902 - truncated / corrupt chunk: raised below
            err = e
            break
        if group and t != group[0][1]:
            yield from sorted(group, key=lambda m: rank(m[0].topic))
            group = []
        group.append((conn, t, raw, msg))
    yield from sorted(group, key=lambda m: rank(m[0].topic))
    if err is not None:
        raise err


def read_log(path: Path, arm: sm.Arm, topics: TopicMap = TopicMap(), *,
             inputs: InputConfig | None = None, tolerance_s: float = 0.05,
             keep_raw: bool = False, progress=None) -> LogData:
    """Read and align a log; see the module docstring.

    ``inputs`` is the node's configuration (:meth:`InputConfig.from_file` of its parameter
    file); the default is the node's defaults with no configured loads.  The arm's
    ``calibration`` applies as on the node; the measured series before it is kept
    (``series_t_ns``, ``series_pa``) for fitting one.
    """
    inputs = inputs or InputConfig()
    if topics.base_frame or topics.tip_frame:
        import dataclasses
        inputs = dataclasses.replace(inputs, base_frame=topics.base_frame or inputs.base_frame,
                                     tip_frame=topics.tip_frame or inputs.tip_frame)
    path = Path(path)
    if not path.exists():
        raise LogError(f'no such log: {path}')
    if path.is_dir() and not any(path.iterdir()):
        raise LogError(f'empty log directory: {path}')
    if path.is_file() and path.stat().st_size == 0:
        raise LogError(f'empty log file: {path}')
    if not (isinstance(tolerance_s, (int, float)) and math.isfinite(tolerance_s)
            and tolerance_s > 0):
        raise LogError(f'tolerance must be a finite time > 0 s, got {tolerance_s!r}')
    try:
        reader = bagio.open_reader(path)
        reader.open()
    except Exception as err:  # noqa: B902 - rosbags raises several types for bad files
        reader = _salvage_reader(path, err)
    try:
        data = _read(reader, path, arm, topics, inputs, tolerance_s, keep_raw, progress)
    except _Damaged as err:
        # The index opened but a chunk or a page did not: read what is readable instead.
        reader.close()
        reader = None  # type: ignore[assignment]  # closed: not again if salvage fails
        reader = _salvage_reader(path, err.__cause__)
        data = _read(reader, path, arm, topics, inputs, tolerance_s, keep_raw, progress)
    finally:
        if reader is not None:
            reader.close()
    lost = getattr(reader, 'lost', None)
    if lost:
        span = (data.end_ns - data.start_ns) / 1e9
        data.truncated = f'log damaged: {lost}; replayed {span:.2f} s, {len(data.samples)} samples'
    return data


class _Damaged(Exception):
    """rosbags stopped inside the log (its ``__cause__``): salvage instead."""


def _salvage_reader(path: Path, err):
    """The salvage reader of a log rosbags cannot read (:mod:`softarm_ros.salvage`)."""
    from ..salvage import Db3SalvageReader, McapSalvageReader
    mc = bagio.mcap_file(path)
    db = sorted(path.glob('*.db3')) if path.is_dir() else (
        [path] if path.suffix == '.db3' else [])
    reader: McapSalvageReader | Db3SalvageReader
    if mc is not None:
        reader = McapSalvageReader(mc)
    elif len(db) == 1:
        reader = Db3SalvageReader(db[0], bagio.message_count(path))
    else:
        raise LogError(f'cannot open {path} as a rosbag2 directory (with metadata.yaml) '
                       f'or an .mcap file: {type(err).__name__}: {err}') from err
    try:
        reader.open()
    except OSError as e:
        raise LogError(f'cannot read {path}: {e} (after {type(err).__name__}: {err})') from e
    if not reader.message_count:
        raise LogError(f'cannot read {path}: no readable message'
                       + (f' ({reader.lost})' if reader.lost else '')) from err
    return reader


def _read(reader, path, arm, tm, inputs, tolerance_s, keep_raw, progress) -> LogData:
    present = {c.topic: c.msgtype for c in reader.connections}
    if reader.message_count == 0 or not present:
        raise LogError(f'empty log: {path} has no messages')
    mode, layout, body_of, per = _check_topics(present, arm, tm)
    want = inputs.values.get('input_mode', mode)
    if inputs.source is not None and want != mode and not (
            want == 'array' and tm.pressures in present):
        topics = sorted(per) if want == 'per_channel' else [tm.pressures]
        raise LogError(f'{inputs.source} sets input_mode {want!r} (topics {topics}), but '
                       f'the log carries its pressures {mode.replace("_", "-")}: the node '
                       'would see no input; set input_mode to match the log')
    data = LogData(topics=present, pressure_mode=mode, start_ns=reader.start_time,
                   metadata=bagio.custom_metadata(path) if path.is_dir() else {},
                   config=inputs)
    core = EstimatorCore(arm, inputs.scene, inputs.settings)
    stage = InputStage(core, inputs)
    index = {t: arm.channels.index(c) for t, c in per.items()}
    n_pl = arm.n_plates
    frame: dict = {}
    last_header: dict = {}
    tol = int(tolerance_s * 1e9)
    imu_of = {c.topic: int(c.topic[len(IMU_PREFIX):]) for c in reader.connections
              if c.topic.startswith(IMU_PREFIX) and c.topic[len(IMU_PREFIX):].isdigit()
              and c.msgtype == IMU and int(c.topic[len(IMU_PREFIX):]) < n_pl}
    imu_latest: dict = {}
    wanted = [c for c in reader.connections if c.topic in per or c.topic in (
        tm.pressures, tm.wrench, tm.plates) or c.topic in body_of or c.topic in imu_of]
    it = _instant_order(reader, wanted, lambda topic: 0 if topic == tm.wrench else 1)
    while True:
        try:
            conn, t, raw, msg = next(it)
        except StopIteration:
            break
        except Exception as err:  # noqa: B902 - truncated / corrupt chunk
            if isinstance(reader, bagio.AnyReader):
                raise _Damaged() from err
            data.truncated = (f'log damaged after {(data.end_ns - data.start_ns) / 1e9:.2f} s '
                              f'({len(data.samples)} samples kept): {type(err).__name__}: {err}')
            break
        data.end_ns = t
        if keep_raw:
            data.raw.append((conn.topic, conn.msgtype, t, bytes(raw)))
        if progress is not None:
            progress(t)
        stamp = getattr(getattr(msg, 'header', None), 'stamp', None)
        if stamp is not None:
            ns = stamp.sec * 1_000_000_000 + stamp.nanosec
            if ns < last_header.get(conn.topic, -1):
                data.clock_jumps += 1
            last_header[conn.topic] = ns
        topic = conn.topic
        if topic in per or (topic == tm.pressures and mode == 'array'):
            finite = finite_reading(msg)
            bad_before = core.stats.bad_inputs
            if topic in per:
                stage.channel(index[topic], msg, t)
            else:
                stage.array(msg, t)
            if not finite:
                data.bad_pressures += 1
            elif core.stats.bad_inputs > bad_before:
                data.rejected_pressures += 1
            data.series_t_ns.append(t)
            data.series_pa.append(stage.measured.copy())
        elif topic == tm.wrench:
            if stage.wrench(msg, t):
                data.bad_wrenches += 1
        elif topic in imu_of:
            a = msg.linear_acceleration
            c = [float(x) for x in msg.linear_acceleration_covariance]
            cov = None if (c[0] <= 0.0 or not any(c)) else [c[0:3], c[3:6], c[6:9]]
            imu_latest[imu_of[topic]] = (t, (float(a.x), float(a.y), float(a.z)), cov)
        else:
            if topic == tm.plates:
                rows = [_pose_row(p) for p in msg.poses]
                if len(rows) != n_pl:
                    data.incomplete_frames += 1
                    continue
                ready = np.array(rows)
            else:
                key = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                if frame and next(iter(frame)) != key:
                    data.incomplete_frames += 1      # a newer frame began before this one ended
                    frame.clear()
                frame.setdefault(key, {})[body_of[topic]] = _pose_row(msg.pose)
                if len(frame[key]) < n_pl:
                    continue
                ready = np.array([frame[key][i] for i in range(n_pl)])
                frame.clear()
            if not np.isfinite(ready).all() or (np.linalg.norm(ready[:, 3:], axis=1)
                                                 < 1e-9).any():
                data.bad_frames += 1                 # NaN or a zero quaternion: unusable
                continue
            latest = core.latest_input()
            if latest is None or t - latest[1] > tol or core.has_faults():
                data.unaligned += 1
                continue
            data.samples.append(Aligned(t, latest[0], ready, {
                k: (a, cov) for k, (ti, a, cov) in imu_latest.items() if abs(t - ti) <= tol}))
            data.sample_series.append(len(data.series_t_ns) - 1)
    data.channel_faults = core.stats.channel_faults
    data.backward_stamps = core.stats.backward_stamps
    return data
