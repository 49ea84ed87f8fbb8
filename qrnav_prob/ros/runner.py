"""One way to run a node: init, spin until done or Ctrl-C, destroy, shut down (never from a callback)."""

from __future__ import annotations

import time

import rclpy
from rclpy.executors import ExternalShutdownException

LINGER_S = 1.0  # after done: keep spinning this long, so that the last messages (the final status) go out


def run_node(make_node, args=None, done=lambda node: False) -> None:
    rclpy.init(args=args)
    node = make_node()
    try:
        while rclpy.ok() and not done(node):
            rclpy.spin_once(node, timeout_sec=0.1)
        end = time.monotonic() + LINGER_S
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):  # Ctrl-C, or SIGTERM via rclpy's handler
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
