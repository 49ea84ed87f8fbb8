"""One way to run a node: init, spin until Ctrl-C or SIGTERM, destroy, shut down; exit 0, or 2 for bad start input.

Never a traceback: a bad parameter or map at start is one line on stderr (exit 2); a signal at any moment
(while the node builds its model, or inside a callback) ends it cleanly (exit 0). Callbacks that publish while
the context goes down are guarded by the nodes themselves.
"""

from __future__ import annotations

import os
import signal
import sys

import rclpy
from rclpy.exceptions import InvalidTopicNameException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from ..errors import QrnavError

EXIT_BAD_INPUT = 2


class _Stop(BaseException):  # (as KeyboardInterrupt: no callback guard that catches Exception may swallow it)
    pass


def _raise_stop(signum, frame):
    raise _Stop()


def exit_node(code: int) -> None:
    """End a node's process with ``code``: streams flushed, no interpreter finalisation (where a signal that rclpy
    passes on a moment late could still end it with -SIGINT instead of this status)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def run_node(make_node, args=None) -> int:
    # a signal is an orderly stop at any moment: a _Stop or KeyboardInterrupt here, or rclpy's handlers shutting
    # the context down, which ends spin with ExternalShutdownException
    signal.signal(signal.SIGTERM, _raise_stop)
    node = None
    stops = {signal.SIGINT, signal.SIGTERM}
    # held while the node is built (rclpy, DDS and the compiled kernels start up; the threads they start inherit
    # the mask, so later signals come to this thread) and delivered the moment it spins: an orderly stop then
    signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    executor = None
    try:
        rclpy.init(args=args)
        node = make_node()
        executor = SingleThreadedExecutor()  # built here, signals held: one half-built by a Ctrl-C printed tracebacks
        executor.add_node(node)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, stops)
        executor.spin()
    except QrnavError as exc:
        print(f"qrnav: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except InvalidTopicNameException as exc:  # a topic parameter (image_topic, cmd_vel_topic) that ROS refuses
        name = str(exc).splitlines()[-2].strip() if len(str(exc).splitlines()) >= 2 else ""
        print(f"qrnav: parameter value {name or str(exc).splitlines()[0]}: not a valid ROS topic name (letters, "
              "digits, '_', '/', '~', '{}'; not starting with a digit)", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (KeyboardInterrupt, ExternalShutdownException, _Stop):  # Ctrl-C, SIGTERM
        pass
    except Exception as exc:  # noqa: BLE001 (the context went down under a callback: that is a stop too)
        if rclpy.ok():
            raise
        del exc
    finally:
        # stopping: a second signal, or rclpy's handler chaining to ours a moment late, must not interrupt the
        # clean-up
        for stop_signal in stops:
            signal.signal(stop_signal, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, stops)
        if executor is not None:
            try:
                executor.shutdown(timeout_sec=1.0)
            except Exception:  # noqa: BLE001 (already gone with the context)
                pass
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 (already gone with the context)
                pass
        rclpy.try_shutdown()
    return 0
