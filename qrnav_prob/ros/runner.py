"""One way to run a node: init, spin until Ctrl-C or SIGTERM, destroy, shut down; exit 0, or 2 for bad start input.

Never a traceback: a bad parameter or map at start is one line on stderr (exit 2); a signal at any moment
(while the node builds its model, or inside a callback) ends it cleanly (exit 0). Callbacks that publish while
the context goes down are guarded by the nodes themselves.
"""

from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.exceptions import InvalidTopicNameException
from rclpy.executors import ExternalShutdownException

from ..errors import QrnavError

EXIT_BAD_INPUT = 2


class _Stop(Exception):
    pass


def _raise_stop(signum, frame):
    raise _Stop()


def run_node(make_node, args=None) -> int:
    # until rclpy installs its own handlers a signal is an orderly stop; then rclpy's shut the context down
    # (while the node is still being built, too), which ends spin with ExternalShutdownException
    signal.signal(signal.SIGTERM, _raise_stop)
    node = None
    try:
        rclpy.init(args=args)
        node = make_node()
        rclpy.spin(node)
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
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 (already gone with the context)
                pass
        rclpy.try_shutdown()
    return 0
