"""The `qrnav` command line: one entry point, subcommands per job.

Bad input (a map, an argument) prints one line on stderr and exits 2; no
traceback from deep inside.
"""

from __future__ import annotations

import argparse
import sys

from .errors import QrnavError

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from .estimation import DEFAULT_ESTIMATOR

    p = _Parser(prog="qrnav", description="Probabilistic QR road-sign navigator for the TurtleBot4.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    m = sub.add_parser("map", help="check, show and query map files")
    msub = m.add_subparsers(dest="map_command", required=True, parser_class=_Parser)
    c = msub.add_parser("check", help="validate a map file")
    c.add_argument("map", help="map file, or a built-in name (diem, grid3)")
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

    ex = sub.add_parser("experiment", help="Monte Carlo experiments in the simulator")
    exsub = ex.add_subparsers(dest="experiment_command", required=True, parser_class=_Parser)
    k = exsub.add_parser("kidnap", help="kidnap-recovery trials: qrnav_prob beside the original system")
    k.add_argument("--map", default="maps/diem.yaml", help="map file or built-in name")
    k.add_argument("--trials", type=int, default=100)
    k.add_argument("--seed", type=int, default=1)
    k.add_argument("--workers", type=int, default=2)
    k.add_argument("--out", default="out/kidnap", help="folder for trials.csv/jsonl, summary.json, pictures")
    k.add_argument("--estimator", default=DEFAULT_ESTIMATOR,
                   help=f"pf | fg | exact, or several comma-separated (pf,fg): each runs the same trials "
                        f"(default {DEFAULT_ESTIMATOR})")
    k.add_argument("--put-down", choices=["free", "approach"], default="free",
                   help="random free-space pose, or a random approach point (random heading either way)")
    k.add_argument("--silent", action="store_true", help="the put-down is not announced (no KidnapStatus)")
    k.add_argument("--camera", choices=["analytic", "render"], default="analytic")
    k.add_argument("--exact-every", type=int, default=0, metavar="K",
                   help="also run the exact filter on every K-th trial, for the relocalisation gap")
    k.add_argument("--exact-cell", type=float, default=0.1, metavar="M",
                   help="the exact filter's cell size [m] (0.05: 4x the cost, no close-range grid error)")
    k.add_argument("--first-trial", type=int, default=0, metavar="I",
                   help="run trials I .. I+N-1 (same seeds as in a longer run: rerun a trial alone)")
    k.add_argument("--no-baseline", action="store_true")
    k.add_argument("--max-time", type=float, default=900.0, help="simulated seconds per trial")
    k.add_argument("--odometry-noise", type=float, default=1.0, help="scale of the default odometry drift")
    k.add_argument("--json", action="store_true", help="last line: the summary as one JSON object")
    k.set_defaults(func=lambda a: __import__("sim.experiment", fromlist=["run"]).run(a))
    d = sub.add_parser("demo", help="one mission on the DIEM map with a kidnap mid-leg")
    d.add_argument("--map", default="diem")
    d.add_argument("--seed", type=int, default=3)
    d.add_argument("--kidnap-at", type=float, default=60.0, help="simulated seconds before the lift")
    d.add_argument("--camera", choices=["analytic", "render"], default="analytic")
    d.add_argument("--out", default="out/demo")
    d.add_argument("--gif", action="store_true", help="also write an animation")
    d.set_defaults(func=lambda a: __import__("sim.demo", fromlist=["run"]).run(a))

    r = sub.add_parser("ros", help="ROS 2 nodes (need rclpy: the 'ros' extra, or a sourced ROS install)")
    rsub = r.add_subparsers(dest="ros_command", required=True, parser_class=_Parser)
    rc = rsub.add_parser("camera", help="camera node: image in, debounced 'command' and 'sightings' out")
    rc.add_argument("ros_args", nargs="*", help="passed to rclpy (e.g. --ros-args -p ...)")
    rc.set_defaults(func=lambda a: __import__("qrnav_prob.ros.camera_node", fromlist=["main"]).main(
        ["qrnav", *a.ros_args]) or 0)
    rn = rsub.add_parser("navigator", help="localiser + mission navigator node")
    rn.add_argument("ros_args", nargs="*", help="passed to rclpy (e.g. --ros-args -p map:=grid3)")
    rn.set_defaults(func=lambda a: __import__("qrnav_prob.ros.navigator_node", fromlist=["main"]).main(
        ["qrnav", *a.ros_args]) or 0)
    rb = rsub.add_parser("sim-bridge", help="the simulator as a ROS 2 robot and Nav2 (publishes /clock)")
    rb.add_argument("ros_args", nargs="*", help="passed to rclpy (e.g. --ros-args -p speed:=4.0)")
    rb.set_defaults(func=lambda a: __import__("qrnav_prob.ros.sim_bridge", fromlist=["main"]).main(
        ["qrnav", *a.ros_args]) or 0)

    from .bench.cli import add_bench_parser

    add_bench_parser(sub)
    from .perception.cli import add_decode_parser

    add_decode_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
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


def _dispatch_map(args) -> int:
    from . import mapcli

    return {"check": mapcli.check, "show": mapcli.show, "next": mapcli.next_entry,
            "layout": mapcli.layout}[args.map_command](args)


if __name__ == "__main__":
    sys.exit(main())
