# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""softarm-play: publish a log's input topics live, with the recorded timing.

A small stand-in for ``ros2 bag play`` (not on PyPI): reads with rosbags, publishes with
rclpy on the recorded topic names, keeps the recorded header stamps (``--restamp``: stamps
of now: the wall clock, or with ``--clock`` the log time it publishes), and exits when the
log ends.  ``--clock`` also
publishes ``/clock`` (rosgraph_msgs/Clock) with the log time, before every message and
every :data:`CLOCK_PERIOD_S` while waiting, for nodes with ``use_sim_time``.  Only the
topics named on the command line (default: pressures and the tip wrench).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from . import bagio

CLOCK_PERIOD_S = 0.01     # /clock while waiting between messages (ros2 bag play: 40 Hz)
ACK_TIMEOUT_S = 2.0       # at the end, the longest wait for reliable readers' acknowledgements

_TYPES = {
    'sensor_msgs/msg/FluidPressure': ('sensor_msgs.msg', 'FluidPressure'),
    'std_msgs/msg/Float64MultiArray': ('std_msgs.msg', 'Float64MultiArray'),
    'std_msgs/msg/Float32MultiArray': ('std_msgs.msg', 'Float32MultiArray'),
    'geometry_msgs/msg/WrenchStamped': ('geometry_msgs.msg', 'WrenchStamped'),
}


def _rclpy_class(msgtype):
    import importlib
    mod, name = _TYPES[msgtype]
    return getattr(importlib.import_module(mod), name)


def _convert(msg, cls):
    """rosbags dataclass -> rclpy message, field by field (recursively)."""
    out = cls()
    for name in out.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, '__msgtype__'):
            value = _convert(value, type(getattr(out, name)))
        elif hasattr(value, 'tolist'):
            value = value.tolist()
        setattr(out, name, value)
    return out


def _stamp(msg, ns: int):
    if hasattr(msg, 'header'):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(ns), 10 ** 9)


def play(path: Path, topics, rate: float = 1.0, start_delay: float = 1.0, log=print,
         reliable: bool = False, restamp: bool = False, clock: bool = False) -> int:
    """Publish ``topics`` of the log at ``rate`` times real time; returns messages sent.

    Pressures go out with the sensor-data QoS (best effort) as a sensor would, or with
    ``reliable`` as reliable, depth 1000 (with a subscriber overridden to match, nothing
    is dropped on a busy machine).  ``restamp``: header stamps of the wall clock at
    publishing; ``clock``: ``/clock`` carries the log time (module docstring)."""
    node = rclpy.create_node('softarm_player')
    clock_pub = None
    if clock:
        from rosgraph_msgs.msg import Clock
        clock_pub = node.create_publisher(Clock, '/clock', 10)

    def tick(t_ns: int):
        if clock_pub is not None:
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(int(t_ns), 10 ** 9)
            clock_pub.publish(c)
    reader = bagio.open_reader(path)
    reader.open()
    sent = 0
    try:
        conns = [c for c in reader.connections if c.topic in topics and c.msgtype in _TYPES]
        if not conns:
            raise SystemExit(f'softarm-play: none of {sorted(topics)} in {path}; the log has '
                             f'{sorted(c.topic for c in reader.connections)}')
        pubs, classes = {}, {}
        for c in conns:
            classes[c.topic] = _rclpy_class(c.msgtype)
            qos = qos_profile_sensor_data if 'pressure' in c.topic and not reliable else \
                QoSProfile(depth=1000 if reliable else 10,
                           reliability=ReliabilityPolicy.RELIABLE)
            pubs[c.topic] = node.create_publisher(classes[c.topic], c.topic, qos)
        end = time.monotonic() + start_delay           # let subscribers match: every topic
        while time.monotonic() < end or (time.monotonic() < end + 10.0 and not all(
                p.get_subscription_count() for p in pubs.values())):
            rclpy.spin_once(node, timeout_sec=0.05)
        t_log0, t_wall0 = None, time.monotonic()
        for conn, t, raw in reader.messages(connections=conns):
            if t_log0 is None:
                t_log0 = t
            due = t_wall0 + (t - t_log0) / 1e9 / rate
            while clock_pub is not None and due - time.monotonic() > CLOCK_PERIOD_S:
                time.sleep(CLOCK_PERIOD_S)
                now = t_log0 + (time.monotonic() - t_wall0) * rate * 1e9
                tick(min(int(now), t))
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            tick(t)
            msg = _convert(reader.deserialize(raw, conn.msgtype), classes[conn.topic])
            if restamp:                 # now: the log time on /clock, else the wall clock
                _stamp(msg, t if clock_pub is not None else time.time_ns())
            pubs[conn.topic].publish(msg)
            sent += 1
        # Reliable readers acknowledge what they got: wait (bounded) before the node goes,
        # or the last messages in flight are lost with it (the log's last /clock tick was).
        from rclpy.duration import Duration
        for pub in list(pubs.values()) + ([clock_pub] if clock_pub is not None else []):
            if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        log(f'softarm-play: sent {sent} messages in {time.monotonic() - t_wall0:.1f} s')
    finally:
        reader.close()
        node.destroy_node()
    return sent


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='softarm-play', description=__doc__.split('\n')[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('--topics', nargs='*', default=None,
                    help='topics to publish (default: every pressure and wrench topic)')
    ap.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    ap.add_argument('--reliable', action='store_true',
                    help='publish pressures reliable (depth 1000) instead of best effort')
    ap.add_argument('--restamp', action='store_true',
                    help='stamp every message with the wall clock at publishing (for nodes '
                         'on the wall clock; default: the recorded stamps)')
    ap.add_argument('--clock', action='store_true',
                    help='publish /clock with the log time (for use_sim_time nodes)')
    args, ros_args = ap.parse_known_args(argv)
    if not (args.rate > 0 and args.rate < float('inf')):
        print(f'softarm-play: error: --rate must be a finite factor > 0, got {args.rate}',
              file=sys.stderr)
        return 2
    try:
        reader = bagio.open_reader(args.bag)
        reader.open()
        names = args.topics or [c.topic for c in reader.connections if c.msgtype in _TYPES]
        reader.close()
    except Exception as err:  # noqa: B902 - rosbags raises several types for bad files
        print(f'softarm-play: error: cannot open {args.bag}: {err}', file=sys.stderr)
        return 2
    rclpy.init(args=ros_args)
    try:
        play(args.bag, set(names), args.rate, reliable=args.reliable, restamp=args.restamp,
             clock=args.clock)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: B902 - Ctrl-C mid-publish: rclpy's RCLError after shutdown
        if rclpy.ok():
            raise
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
