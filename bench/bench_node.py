#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Throughput and latency of the live node (a benchmark, never a timed test).

Starts ``softarm_estimator`` as a separate process (loopback DDS, private domain), publishes
per-channel FluidPressure at 100, 200 and 500 Hz (a 0.5 Hz sweep 0..90 kPa, so every sample
is a real solve) for the loaded single-segment planar arm and the spatial arm with gravity,
and reports received pose rate, dropped inputs, end-to-end latency (input stamp -> pose
received) median/p99 and the node's CPU use.  Usage: ``.ci/isolated python
bench/bench_node.py [--seconds 5]``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / 'bench' / 'out'
ECHO = '''
import sys, rclpy
from rclpy.qos import qos_profile_sensor_data
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import FluidPressure
rclpy.init()
n = rclpy.create_node('softarm_echo')
pub = n.create_publisher(PointStamped, 'tip', 10)
def cb(m):
    out = PointStamped()
    out.header = m.header
    out.point.x = m.fluid_pressure
    pub.publish(out)
for ch in sys.argv[1:]:
    n.create_subscription(FluidPressure, 'pressure/' + ch, cb, qos_profile_sensor_data)
n.create_publisher(PointStamped, 'tip_wrench_sink', 1)
from geometry_msgs.msg import WrenchStamped
n.create_subscription(WrenchStamped, 'tip_wrench', lambda m: None, 10)
try:
    rclpy.spin(n)
except KeyboardInterrupt:
    pass
'''
CASES = {
    'planar_30mm loaded': ('planar_30mm', [], (-0.67, 0.0, 0.0), 'right'),
    'spatial_40mm gravity': ('spatial_40mm', ['-p', 'gravity:=[0.0, 0.0, -9.81]'],
                             (0.0, 0.0, -0.29), 'a1'),
}


def cpu_seconds(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run_case(name, rates, seconds, echo=False):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import FluidPressure

    import softarm_model as sm
    arm_name, extra, force, driven = CASES[name]
    arm = sm.load_arm(arm_name)
    exe = Path(sys.executable).parent / 'softarm_estimator'
    if echo:      # baseline: a bare rclpy node republishing the driven channel (no model)
        node = subprocess.Popen([sys.executable, '-c', ECHO, driven],
                                stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        name = name + ' [echo baseline]'
    else:
        node = subprocess.Popen([str(exe), '--ros-args', '-p', f'arm_config:={arm_name}',
                                 '-p', 'load_timeout:=0.0', '-p', 'max_rate_hz:=2000.0',
                                 *extra], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    cli = rclpy.create_node('softarm_bench_client', context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(cli)
    spin = ex.spin_once
    got, diag = [], {}
    cli.create_subscription(PointStamped, 'tip', lambda m: got.append(
        (time.time_ns(), m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec)), 100)
    cli.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diag.update(
        {kv.key: kv.value for kv in m.status[0].values}), 10)
    pubs = [cli.create_publisher(FluidPressure, f'pressure/{c}', qos_profile_sensor_data)
            for c in arm.channels]
    wpub = cli.create_publisher(WrenchStamped, 'tip_wrench', 10)
    end = time.monotonic() + 60
    needed = [pubs[arm.channels.index(driven)]] if echo else pubs
    while (any(p.get_subscription_count() == 0 for p in needed)
           or wpub.get_subscription_count() == 0) and time.monotonic() < end:
        spin(timeout_sec=0.05)
    w = WrenchStamped()
    w.header.frame_id = 'softarm_base'
    w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = force
    wpub.publish(w)
    idx = arm.channels.index(driven)
    results = []
    for rate in rates:
        for _warm in range(2):
            spin(timeout_sec=0.2)
        got.clear()
        d0 = int(diag.get('dropped_inputs', 0))
        cpu0, t0 = cpu_seconds(node.pid), time.monotonic()
        k, period = 0, 1.0 / rate
        while time.monotonic() - t0 < seconds:
            target = t0 + k * period
            while time.monotonic() < target:
                spin(timeout_sec=max(0.0, target - time.monotonic()))
            now = time.time_ns()
            p = 45e3 * (1 - math.cos(2 * math.pi * 0.5 * (k * period)))
            for i, pub in enumerate(pubs):
                msg = FluidPressure(fluid_pressure=p if i == idx else 0.0)
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 10 ** 9)
                pub.publish(msg)
            k += 1
        elapsed = time.monotonic() - t0
        cpu = cpu_seconds(node.pid) - cpu0
        tail = time.monotonic() + 1.2
        while time.monotonic() < tail:
            spin(timeout_sec=0.05)
        lat = np.array([(r - s) / 1e6 for r, s in got])
        results.append(dict(case=name, rate_hz=rate, published=k, received=len(got),
                            received_hz=len(got) / elapsed,
                            dropped_inputs=int(diag.get('dropped_inputs', 0)) - d0,
                            latency_median_ms=float(np.median(lat)) if lat.size else None,
                            latency_p99_ms=float(np.percentile(lat, 99)) if lat.size else None,
                            node_cpu_percent=100 * cpu / elapsed,
                            solve_median_ms=diag.get('solve_time_median_ms')))
        r = results[-1]
        print(f"{name:22s} {rate:4d} Hz: received {r['received_hz']:6.1f} Hz poses, dropped "
              f"{r['dropped_inputs']:5d} inputs, latency median {r['latency_median_ms']:.2f} "
              f"ms p99 {r['latency_p99_ms']:.2f} ms, node CPU {r['node_cpu_percent']:.0f} %, "
              f"solve median {r['solve_median_ms']} ms", flush=True)
    ex.shutdown()
    cli.destroy_node()
    rclpy.shutdown(context=ctx)
    node.send_signal(2)
    node.wait(timeout=10)
    return results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=5.0)
    ap.add_argument('--rates', nargs='*', type=int, default=[100, 200, 500])
    args = ap.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '88')
    OUT.mkdir(parents=True, exist_ok=True)
    res = []
    for name in CASES:
        res += run_case(name, args.rates, args.seconds, echo=True)
        res += run_case(name, args.rates, args.seconds)
    (OUT / 'node.json').write_text(json.dumps(res, indent=1))
    print(f'wrote {OUT / "node.json"}')


if __name__ == '__main__':
    main()
