# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The console-script life cycle shared by the nodes: init, spin, one-line configuration
errors (exit 2), clean shutdown on Ctrl-C."""
from __future__ import annotations

import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

import softarm_model as sm


def run_node(make_node, prog: str, args=None) -> int:
    """Spin the node ``make_node()`` builds until shutdown; returns the exit code."""
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (sm.SoftarmError, ParameterException) as err:
        # rclpy refuses an override outside a declared range in a multi-line message
        print(f'{prog}: configuration error: {" ".join(str(err).split())}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
