"""The `qrnav` command line: one entry point, subcommands per job.

Bad input (a map, an argument) prints one line on stderr and exits 2; no
traceback from deep inside.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from importlib.metadata import entry_points

from .bench.cli import add_bench_parser
from .errors import QrnavError
from .perception.cli import add_decode_parser

EXIT_BAD_INPUT = 2
PLUGIN_GROUP = "qrnav.commands"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="qrnav", description="Probabilistic QR road-sign navigator for the TurtleBot4.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    m = sub.add_parser("map", help="check, show and query map files")
    msub = m.add_subparsers(dest="map_command", required=True, parser_class=_Parser)
    c = msub.add_parser("check", help="validate a map file")
    c.add_argument("map", help="map file, or a built-in name (diem, grid3, tee)")
    s = msub.add_parser("show", help="print nodes, edges and signs; --png draws the map")
    s.add_argument("map")
    s.add_argument("--png", metavar="OUT", help="write a picture of the map")
    n = msub.add_parser("next", help="the transition table entry for NODE HEADING COMMAND")
    n.add_argument("map")
    n.add_argument("node")
    n.add_argument("heading")
    n.add_argument("cmd", metavar="COMMAND")
    lay = msub.add_parser("layout", help="print a routing sign layout (YAML) toward a STOP node")
    lay.add_argument("map")
    lay.add_argument("--stop", required=True, help="the STOP node")
    lay.add_argument("--ids", action="store_true", help="payloads carry the node as sign id (C:LEFT)")
    lay.add_argument("--size", type=float, default=0.20, help="printed code size [m]")

    r = sub.add_parser("ros", help="ROS 2 nodes (need rclpy: the 'ros' extra, or a sourced ROS install)")
    rsub = r.add_subparsers(dest="ros_command", required=True, parser_class=_Parser)
    rc = rsub.add_parser("camera", help="camera node: image in, debounced 'command' and 'sightings' out")
    rc.add_argument("ros_args", nargs="*", help="passed to rclpy (e.g. --ros-args -p ...)")
    rc.set_defaults(func=lambda a: _ros_main("camera_node", a))
    rn = rsub.add_parser("navigator", help="localiser + mission navigator node")
    rn.add_argument("ros_args", nargs="*", help="passed to rclpy (e.g. --ros-args -p map:=grid3)")
    rn.set_defaults(func=lambda a: _ros_main("navigator_node", a))
    rp = rsub.add_parser("params", help="print the nodes' params YAML, every parameter at its default")
    rp.set_defaults(func=_print_params)

    bsub = add_bench_parser(sub)
    add_decode_parser(sub)
    _register_plugins({"": sub, "ros": rsub, "bench": bsub})
    return p


def _register_plugins(groups: dict) -> None:
    """Subcommands of installed plugins (entry points in group ``qrnav.commands``; the simulator is one).

    The library never imports them itself: a plugin that is not installed (or fails to import) leaves its
    commands out, and says why under ``qrnav --help``.
    """
    for ep in entry_points(group=PLUGIN_GROUP):
        try:
            register = ep.load()
        except ImportError as exc:
            groups[""].add_parser(ep.name, help=f"(unavailable: {exc})")
            continue
        register(groups, _Parser)


def _stop(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """The command line. SIGINT and SIGTERM are an orderly stop from here on (a node exits 0, another command
    130); bad input is one line and exit 2."""
    previous = signal.signal(signal.SIGTERM, _stop)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        argv = list(sys.argv[1:] if argv is None else argv)
        if argv[:1] == ["ros"]:
            return 0
        print("qrnav: interrupted", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


def _main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_tail = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []  # rclpy's own arguments
    args = parser.parse_args(argv[: len(argv) - len(ros_tail)])
    if hasattr(args, "ros_args"):
        args.ros_args = ros_tail
    try:
        return int(args.func(args) if hasattr(args, "func") else _dispatch_map(args) or 0)
    except QrnavError as exc:
        print(f"qrnav: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        return 0


def _ros_main(module: str, args) -> int:
    """A ROS node's main: imported only when asked for (rclpy is optional: the 'ros' extra or a sourced ROS).

    Ctrl-C and SIGTERM are held during the import (a signal inside a compiled extension's start-up ended the
    process with -SIGINT and no word) and delivered right after it: an orderly stop."""
    stops = {signal.SIGINT, signal.SIGTERM}
    signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    try:
        node_module = importlib.import_module(f"qrnav_prob.ros.{module}")
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, stops)
    node_module.main(["qrnav", *args.ros_args])
    return 0


def _print_params(args) -> int:
    from .ros.node_config import params_yaml  # (no rclpy needed: the config dataclasses only)

    print(params_yaml(), end="")
    return 0


def _dispatch_map(args) -> int:
    from . import mapcli  # (numpy and OpenCV: slow imports the ros commands do not wait for)

    return {"check": mapcli.check, "show": mapcli.show, "next": mapcli.next_entry,
            "layout": mapcli.layout}[args.map_command](args)


if __name__ == "__main__":
    sys.exit(main())
