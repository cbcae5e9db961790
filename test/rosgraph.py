# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Helpers for tests on a real ROS graph: a node process started as a user would, and a
client with its own rclpy Context on the same private domain (loopback discovery only)."""
from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

from conftest import ROOT, ros_env


def executable(name: str) -> list:
    """The console script as installed (venv bin), else the module."""
    exe = Path(sys.executable).parent / name
    if exe.exists():
        return [str(exe)]
    found = shutil.which(name)
    return [found] if found else [sys.executable, '-m', f'softarm_ros.{name}']


class NodeProcess:
    """``softarm_estimator`` in a subprocess on ``domain``; stop() sends SIGINT."""

    def __init__(self, domain: int, params: dict, name: str = 'softarm_estimator',
                 ros_args: tuple = ()):
        args = executable(name) + ['--ros-args', *ros_args]
        for k, v in params.items():
            args += ['-p', f'{k}:={v}']
        self.proc = subprocess.Popen(args, cwd=ROOT, env=ros_env(domain), text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 5.0) -> tuple[int, float, str]:
        t0 = time.monotonic()
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        return self.proc.returncode, time.monotonic() - t0, out


class Client:
    """A test-side node with its own Context; records every message per topic."""

    def __init__(self, domain: int):
        import rclpy
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.rclpy = rclpy
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node('softarm_test_client', context=self.ctx)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.got = defaultdict(list)
        self.subs = {}

    def listen(self, msg_type, topic, qos=10):
        self.subs[topic] = self.node.create_subscription(
            msg_type, topic, lambda m, t=topic: self.got[t].append(m), qos)

    def unlisten(self, topic):
        self.node.destroy_subscription(self.subs.pop(topic))

    def publisher(self, msg_type, topic, qos=10):
        return self.node.create_publisher(msg_type, topic, qos)

    def spin(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def wait_for(self, predicate, timeout: float = 10.0, poke=None) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            if poke is not None:
                poke()
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def wait_matched(self, pub, timeout: float = 10.0) -> bool:
        return self.wait_for(lambda: pub.get_subscription_count() > 0, timeout)

    def call(self, srv_type, name: str, request=None, timeout: float = 10.0):
        """Call service ``name`` and return its response (AssertionError on a timeout)."""
        cli = self.node.create_client(srv_type, name)
        try:
            assert self.wait_for(cli.service_is_ready, timeout), f'no service {name}'
            future = cli.call_async(request if request is not None else srv_type.Request())
            assert self.wait_for(future.done, timeout), f'{name} did not answer'
            return future.result()
        finally:
            self.node.destroy_client(cli)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


@contextlib.contextmanager
def graph(domain: int, params: dict, **kwargs):
    """A node process and a client on ``domain``; both torn down on exit."""
    node = NodeProcess(domain, params, **kwargs)
    client = Client(domain)
    try:
        yield node, client
    finally:
        client.close()
        node.stop()

