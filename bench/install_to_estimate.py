#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Seconds from a fresh install to the first estimate (a benchmark, never a timed test).

For this tree and for release 0.2.0 (a git worktree, as ``bench_release.py`` makes), in the
same run: a clean clone (no kernel cache) is built with ``colcon build`` into a fresh
workspace, then the installed ``softarm_estimator`` is started on the spatial arm under
gravity while a client publishes its pressures at 50 Hz; reported are the build time and
the time from the node's start to its first ``tip``.  This tree compiles its kernels
during the install step (``setup.py``); release 0.2 compiles them at the node's first
start.  Usage: ``.ci/isolated python bench/install_to_estimate.py``.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / 'bench' / 'out'
COLCON = Path(sys.executable).parent / 'colcon'
SKIP = shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log', '*.egg-info', 'out',
                              '.pytest_cache', '.hypothesis', '.mypy_cache', '__pycache__',
                              'mutants', '_build')


def build(tree: Path, ws: Path) -> float:
    shutil.copytree(tree, ws / 'src' / 'softarm_ros', ignore=SKIP)
    t0 = time.perf_counter()
    res = subprocess.run([str(COLCON), 'build', '--event-handlers', 'console_direct+'],
                         cwd=ws, capture_output=True, text=True, timeout=3600)
    if res.returncode:
        raise SystemExit(res.stdout[-3000:] + res.stderr[-3000:])
    return time.perf_counter() - t0


def first_estimate(ws: Path, timeout_s: float = 900.0) -> float:
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import FluidPressure
    inst = ws / 'install' / 'softarm_ros'
    site = next(inst.glob('lib/python3*/site-packages'))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site)] + [
        p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    exe = inst / 'lib' / 'softarm_ros' / 'softarm_estimator'
    channels = [f'a{k}' for k in range(1, 7)]
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    cli = rclpy.create_node('softarm_install_bench', context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(cli)
    got = []
    cli.create_subscription(PointStamped, 'tip', lambda m: got.append(time.perf_counter()), 10)
    pubs = [cli.create_publisher(FluidPressure, f'pressure/{c}', qos_profile_sensor_data)
            for c in channels]
    t0 = time.perf_counter()
    node = subprocess.Popen([sys.executable, str(exe), '--ros-args', '-p',
                             'arm_config:=spatial_40mm', '-p', 'gravity:=[0.0, 0.0, -9.81]'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    try:
        while not got and time.perf_counter() - t0 < timeout_s:
            for i, pub in enumerate(pubs):
                pub.publish(FluidPressure(fluid_pressure=60e3 if i == 0 else 0.0))
            ex.spin_once(timeout_sec=0.02)
    finally:
        node.send_signal(2)
        try:
            node.wait(timeout=20)
        except subprocess.TimeoutExpired:
            node.kill()
        ex.shutdown()
        cli.destroy_node()
        rclpy.shutdown(context=ctx)
    return (got[0] - t0) if got else float('inf')


def main() -> int:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '89')
    sys.path.insert(0, str(ROOT / 'bench'))
    from bench_release import _worktree
    rows = {}
    for name, tree in (('this tree', ROOT), ('release 0.2.0', _worktree())):
        with tempfile.TemporaryDirectory(prefix='softarm-install-') as tmp:
            ws = Path(tmp)
            b = build(tree, ws)
            f = first_estimate(ws)
            rows[name] = dict(colcon_build_s=b, node_start_to_first_estimate_s=f)
            print(f'{name:14s}: colcon build {b:6.1f} s, node start -> first estimate '
                  f'{f:6.1f} s, install -> estimate {b + f:6.1f} s', flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / 'install_to_estimate.json').write_text(json.dumps(rows, indent=1))
    import docs_page
    docs_page.write('install', 'install_to_estimate.py', [
        '| tree | colcon build [s] | node start -> first estimate [s] |', '|---|---|---|'] + [
        f"| {k} | {v['colcon_build_s']:.1f} | {v['node_start_to_first_estimate_s']:.1f} |"
        for k, v in rows.items()])
    return 0


if __name__ == '__main__':
    sys.exit(main())
