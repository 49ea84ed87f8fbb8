"""The simulator's `qrnav` subcommands, registered through the `qrnav.commands` entry point.

`qrnav experiment ...`, `qrnav demo`, `qrnav ros sim-bridge`, `qrnav bench estimator`: the library's
command line finds them here; it never imports the simulator itself.
"""

from __future__ import annotations

import importlib

from qrnav_prob.defaults import DEFAULT_CAMERA_PROFILE, DEFAULT_ESTIMATOR, camera_profile_names


def _run(module: str, function: str = "run"):
    """A subcommand's handler, importing its module when the subcommand runs (keeps `qrnav --help` quick)."""
    return lambda args: getattr(importlib.import_module(module), function)(args)


def add_cell_flags(k) -> None:
    """What one experiment cell is: a scenario and the flags that override it (the sweep file's axes)."""
    k.add_argument("--scenario", help="a scenario: shipped name (kidnap, demo-diem, demo-grid3) or YAML file "
                                      "(default: kidnap)")
    k.add_argument("--map", help="map file or built-in name (default: the scenario's, diem)")
    k.add_argument("--estimator", default=DEFAULT_ESTIMATOR,
                   help=f"pf | fg | exact, or several comma-separated (pf,fg): each runs the same trials "
                        f"(default {DEFAULT_ESTIMATOR})")
    k.add_argument("--policy", default="active",
                   help="the evidence policy while unsure: active, passive, or both comma-separated (passive,active):"
                        " each runs the same trials (default active)")
    k.add_argument("--camera-profile", help=f"the camera, in the world and on the robot: "
                                            f"{', '.join(camera_profile_names())} or a YAML file "
                                            f"(default: the scenario's, {DEFAULT_CAMERA_PROFILE})")
    k.add_argument("--odometry-drift", help="the world's odometry drift, 1-sigma fraction of distance (0.05) or a "
                                            "profile; the estimators assume the same (default 0.05)")
    k.add_argument("--filter-drift", help="the drift the estimators assume instead (a mismatch row)")
    k.add_argument("--camera", choices=["analytic", "render"],
                   help="analytic: readings from the fitted detection model; render: real frames through the reader")
    k.add_argument("--kidnaps", type=int, help="lifts per trial (default 1)")
    k.add_argument("--put-down", choices=["free", "approach"],
                   help="random free-space pose, or a random approach point (random heading either way)")
    k.add_argument("--silent", action="store_true", help="the put-down is not announced (no kidnap_status)")
    k.add_argument("--exact-every", type=int, default=0, metavar="K",
                   help="also run the exact filter on every K-th trial, for the relocalisation gap")
    k.add_argument("--exact-cell", type=float, default=0.1, metavar="M",
                   help="the exact filter's cell size [m] (0.05: 4x the cost, no close-range grid error)")
    k.add_argument("--no-baseline", action="store_true", help="do not run the original system beside ours")
    k.add_argument("--id-layout", action="store_true",
                   help="also run each policy on the map's signs with unique ids (NODE:COMMAND payloads), the bound "
                        "that printing ids buys")
    k.add_argument("--max-time", type=float, help="simulated seconds per trial (default: the scenario's, 900)")


def add_engine_flags(k, default_out: str) -> None:
    k.add_argument("--workers", type=int, default=2, help="local worker processes (1: in this process)")
    k.add_argument("--scheduler", metavar="ADDR", help="a running Dask scheduler instead (tcp://HOST:8786)")
    k.add_argument("--out", default=default_out, help="folder for the rows, the summary and the pictures")
    k.add_argument("--force", action="store_true", help="replace another experiment's rows in --out")
    k.add_argument("--record", choices=["failures", "all", "none"], default="none",
                   help="write MCAP replays of our runs (failed ones, or all) to OUT/replays (Foxglove, ros2 bag play)")
    k.add_argument("--json", action="store_true", help="last line: the summary as one JSON object")


# size: one table of the experiment commands and their flags, read top to bottom like their --help
def register(groups: dict, parser_class) -> None:
    sub = groups[""]
    ex = sub.add_parser("experiment", help="Monte Carlo experiments in the simulator")
    exsub = ex.add_subparsers(dest="experiment_command", required=True, parser_class=parser_class)
    k = exsub.add_parser("kidnap", help="kidnap-recovery trials: qrnav_prob beside the original system")
    add_cell_flags(k)
    k.add_argument("--trials", type=int, default=100)
    k.add_argument("--seed", type=int, default=1)
    k.add_argument("--first-trial", type=int, default=0, metavar="I",
                   help="run trials I .. I+N-1 (same seeds as in a longer run: rerun a trial alone)")
    add_engine_flags(k, "out/kidnap")
    k.set_defaults(func=_run("sim.experiment"))

    sw = exsub.add_parser("sweep", help="experiment cells over a grid of flags, on the same trials (SWEEP.yaml)")
    sw.add_argument("sweep", metavar="SWEEP.yaml", help="the sweep file: trials, seed, base, grid and/or cells")
    add_engine_flags(sw, "out/sweep")
    sw.set_defaults(func=_run("sim.sweep"))
    rp = exsub.add_parser("replay", help="what a replay (MCAP) holds, and its picture")
    rp.add_argument("file", metavar="FILE", help="a replay: OUT/replays/*.mcap")
    rp.add_argument("--png", metavar="OUT", help="draw it: the map, true and estimated paths, particles, decisions")
    rp.set_defaults(func=_run("sim.replay"))

    d = sub.add_parser("demo", help="one kidnapped mission, told as it happens (DIEM by default)")
    d.add_argument("--map", default="diem", help="a built-in map or a map file (its demo-NAME scenario if shipped)")
    d.add_argument("--scenario", help="a scenario (shipped name or YAML file) instead of the map's demo")
    d.add_argument("--seed", type=int, default=3)
    d.add_argument("--camera", choices=["analytic", "render"], help="the simulated camera (default: the scenario's)")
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
    g = groups["bench"].add_parser("grid-convergence", help="the exact grid filter's error against finer cells, "
                                                            "and the particle filter's")
    g.add_argument("--map", default="diem")
    g.add_argument("--cells", default="0.1,0.05,0.025", help="cell sizes [m], the finest is the reference "
                                                             "(0.025 on DIEM: ~8 min, 2.5 GB)")
    g.add_argument("--json", action="store_true", help="last line: one JSON object")
    g.set_defaults(func=_run("sim.bench.grid_convergence"))

    r = groups["bench"].add_parser("robot", help="CPU per robot-second, stage by stage (reader, estimator, navigator,"
                                                 " executor), and memory, on a simulated mission")
    r.add_argument("--profile", default=DEFAULT_CAMERA_PROFILE,
                   help=f"camera profile ({', '.join(camera_profile_names())} or a YAML file)")
    r.add_argument("--map", default="diem")
    r.add_argument("--seconds", type=float, default=120.0, help="robot time simulated (default 120)")
    r.add_argument("--seed", type=int, default=1)
    r.add_argument("--replays", type=int, default=3, help="replays of the recorded stream; each figure is its "
                                                          "best replay's (default 3)")
    r.add_argument("--json", action="store_true", help="last line: one JSON object")
    r.set_defaults(func=_run("sim.bench.robot"))

    g = groups["bench"].add_parser("engine", help="the experiment engine: one worker beside a local cluster, on the "
                                                  "same trials")
    g.add_argument("--trials", type=int, default=40)
    g.add_argument("--map", default="diem")
    g.add_argument("--seed", type=int, default=1)
    g.add_argument("--workers", type=int, default=2)
    g.add_argument("--json", action="store_true", help="last line: one JSON object")
    g.set_defaults(func=_run("sim.bench.engine"))
