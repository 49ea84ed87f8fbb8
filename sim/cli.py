"""The simulator's `qrnav` subcommands, registered through the `qrnav.commands` entry point.

`qrnav experiment ...`, `qrnav demo`, `qrnav ros sim-bridge`, `qrnav bench estimator`: the library's
command line finds them here; it never imports the simulator itself.
"""

from __future__ import annotations

import importlib

from qrnav_prob.estimation import DEFAULT_ESTIMATOR


def _run(module: str, function: str = "run"):
    """A subcommand's handler, importing its module when the subcommand runs (keeps `qrnav --help` quick)."""
    return lambda args: getattr(importlib.import_module(module), function)(args)


def register(groups: dict, parser_class) -> None:
    sub = groups[""]
    ex = sub.add_parser("experiment", help="Monte Carlo experiments in the simulator")
    exsub = ex.add_subparsers(dest="experiment_command", required=True, parser_class=parser_class)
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
    k.set_defaults(func=_run("sim.experiment"))

    d = sub.add_parser("demo", help="one mission on the DIEM map with a kidnap mid-leg")
    d.add_argument("--map", default="diem")
    d.add_argument("--seed", type=int, default=3)
    d.add_argument("--kidnap-at", type=float, default=60.0, help="simulated seconds before the lift")
    d.add_argument("--camera", choices=["analytic", "render"], default="analytic")
    d.add_argument("--out", default="out/demo")
    d.add_argument("--gif", action="store_true", help="also write an animation")
    d.set_defaults(func=_run("sim.demo"))

    rb = groups["ros"].add_parser("sim-bridge", help="the simulator as a ROS 2 robot and Nav2 (publishes /clock)")
    rb.add_argument("ros_args", nargs="*", help="passed to rclpy (e.g. --ros-args -p speed:=4.0)")
    rb.set_defaults(func=lambda a: importlib.import_module("sim.ros_bridge").main(["qrnav", *a.ros_args]) or 0)

    e = groups["bench"].add_parser("estimator", help="particle filter updates/s vs a per-particle loop, PF vs exact")
    e.add_argument("--json", action="store_true", help="last line: one JSON object")
    e.add_argument("--seed", type=int, default=1)
    e.add_argument("--map", default="diem")
    e.add_argument("--tv-seeds", type=int, default=8, metavar="N",
                   help="PF seeds per drive in the total-variation part (0: skip it; it takes ~1.5 min)")
    e.add_argument("--tv-cell", type=float, default=0.05, metavar="M",
                   help="the reference grid's cells [m] (0.025: finer, ~6x slower)")
    e.set_defaults(func=_run("sim.bench.estimator"))
