# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""``make run``: the estimator live on a bundled log, over a loopback ROS 2 graph.

Starts ``softarm_estimator`` (subprocess) on the log's arm, plays the log's pressure and
load topics into it (``softarm-play``, subprocess), and monitors the predicted tip against
the log's motion-capture tip: one line per second, a summary table at the end.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import softarm_model as sm

ROOT = Path(__file__).resolve().parents[1]
LOGS = {'planar': ('bags/planar_30mm_cable', 'planar_30mm',
                   'bags/planar_30mm_cable.scene.yaml'),
        'spatial': ('bags/spatial_40mm_gravity_tip', 'spatial_40mm',
                    'bags/spatial_40mm_gravity_tip.scene.yaml')}


def scene_parameters(scene: sm.Loads) -> list:
    """Node ``-p`` arguments for a scene (gravity, one cable, friction)."""
    args = []
    if scene.gravity is not None:
        args += ['-p', f'gravity:={list(scene.gravity)}']
    if scene.cables:
        c = scene.cables[0]
        args += ['-p', f'cable_tension:={c.tension}', '-p', f'cable_anchor:={list(c.anchor)}']
    if scene.friction is not None:
        args += ['-p', f'friction_mu:={scene.friction.mu}',
                 '-p', f'friction_direction:={list(scene.friction.direction)}']
    return args


def _exe(script, module):
    exe = Path(sys.executable).parent / script
    return [str(exe)] if exe.exists() else [sys.executable, '-m', module]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='softarm-demo', description=__doc__.split('\n')[0])
    ap.add_argument('--log', choices=sorted(LOGS), default='planar')
    ap.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    ap.add_argument('--bag', type=Path, help='another log (with --arm and --scene)')
    ap.add_argument('--arm', help='arm file or bundled name for --bag')
    ap.add_argument('--scene', type=Path, help='scene loads YAML for --bag')
    ap.add_argument('--pressure-resolution', type=float, default=None,
                    help='Pa: the node reuses a result while inputs change less (node '
                         'default 200 Pa; 0 solves every input)')
    args = ap.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '77')
    if args.bag:
        bag, arm_name, scene_file = args.bag, args.arm or 'planar_30mm', args.scene
    else:
        bag, arm_name, scene_file = (ROOT / p if '/' in p else p for p in LOGS[args.log])
    arm = sm.load_arm(arm_name)
    scene = sm.load_scene(scene_file) if scene_file else sm.Loads()
    from .replay.logread import read_log
    from .replay.metrics import to_base_frame
    log = read_log(bag, arm)
    t_meas = np.array([s.stamp_ns for s in log.samples])
    tip_meas = np.array([to_base_frame(s.plates_world)[-1] for s in log.samples])

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped
    extra = [] if args.pressure_resolution is None else [
        '-p', f'pressure_resolution:={float(args.pressure_resolution)}']
    node_proc = subprocess.Popen(_exe('softarm_estimator', 'softarm_ros.estimator_node') + [
        '--ros-args', '-p', f'arm_config:={arm_name}', *scene_parameters(scene), *extra])
    rclpy.init()
    mon = rclpy.create_node('softarm_demo_monitor')
    rows, diag = [], {}

    def on_tip(msg):
        # Pair each estimate with the measurement of the same instant: the estimate carries
        # its input's stamp, and the log's mocap frames share the pressure stamps.
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        k = int(np.clip(np.searchsorted(t_meas, ns), 0, len(t_meas) - 1))
        if k and abs(t_meas[k - 1] - ns) < abs(t_meas[k] - ns):
            k -= 1
        p = np.array([msg.point.x, msg.point.y, msg.point.z])
        rows.append((ns, p, tip_meas[k], abs(t_meas[k] - ns) < 1_000_000))
    mon.create_subscription(PointStamped, 'tip', on_tip, 50)
    mon.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diag.update(
        {kv.key: kv.value for kv in m.status[0].values}), 10)  # type: ignore[attr-defined]
    print(f'softarm demo: {arm.name} on {Path(bag).name} (synthetic log), ROS_DOMAIN_ID='
          f'{os.environ["ROS_DOMAIN_ID"]}, loopback discovery', flush=True)
    ready = time.monotonic() + 60.0        # the node is up once it listens for pressures
    topic = f'/pressure/{arm.channels[0]}'
    while mon.count_subscribers(topic) == 0 and time.monotonic() < ready:
        rclpy.spin_once(mon, timeout_sec=0.1)
    player = subprocess.Popen(_exe('softarm-play', 'softarm_ros.player')
                              + [str(bag), '--rate', str(args.rate)])
    t_last = time.monotonic()
    try:
        while player.poll() is None:
            rclpy.spin_once(mon, timeout_sec=0.05)
            if time.monotonic() - t_last >= 1.0 and rows:
                t_last = time.monotonic()
                ns, p, m, _ok = rows[-1]
                print(f't={(ns - log.start_ns) / 1e9:6.1f} s  tip model [{1e3 * p[0]:7.1f} '
                      f'{1e3 * p[2]:7.1f}] mm  measured [{1e3 * m[0]:7.1f} {1e3 * m[2]:7.1f}] '
                      f'mm  error {1e3 * np.linalg.norm(p - m):5.1f} mm  solve '
                      f'{diag.get("solve_time_median_ms", "?")} ms', flush=True)
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            rclpy.spin_once(mon, timeout_sec=0.05)
    finally:
        mon.destroy_node()
        rclpy.try_shutdown()
        node_proc.send_signal(2)
        node_proc.wait(timeout=10)
    err = np.array([np.linalg.norm(p - m) for _ns, p, m, ok in rows if ok])
    print('\nsummary (predicted vs measured tip, synthetic log)')
    print(f'  poses received      {len(rows)} ({len(err)} matched to a measurement)')
    if err.size:
        print(f'  tip error [mm]      mean {1e3 * err.mean():.2f}  median '
              f'{1e3 * np.median(err):.2f}  max {1e3 * err.max():.2f}')
    for key in ('solves', 'dropped_inputs', 'reused_results', 'bad_inputs',
                'convergence_failures', 'solve_time_median_ms', 'solve_time_max_ms'):
        print(f'  {key:19s} {diag.get(key, "n/a")}')
    return 0 if err.size else 1


if __name__ == '__main__':
    sys.exit(main())
