"""`qrnav bench ...` subcommands."""

from __future__ import annotations

import importlib

from ..defaults import DEFAULT_CAMERA_PROFILE, camera_profile_names


def add_bench_parser(sub):
    """`qrnav bench perception` (the simulator's plugin adds its own benchmarks); returns the bench subparsers."""
    b = sub.add_parser("bench", help="benchmarks (figures beside a same-run baseline)")
    bsub = b.add_subparsers(dest="bench_command", required=True, parser_class=type(b))
    p = bsub.add_parser("perception", help="decode rate vs distance/yaw for each backend, latency, pose error")
    p.add_argument("--json", action="store_true", help="last line: one JSON object")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--frames", type=int, default=20, help="frames per (distance, yaw) cell")
    p.add_argument("--quick", action="store_true", help="a coarser grid, for a smoke run")
    p.add_argument("--profile", default=DEFAULT_CAMERA_PROFILE,
                   help=f"camera profile: {', '.join(camera_profile_names())} or a YAML file "
                        f"(default {DEFAULT_CAMERA_PROFILE})")
    p.add_argument("--reader-only", action="store_true", help="only the project's reader (no raw backends)")
    p.add_argument("--fit", metavar="JSON", help="also fit the profile's detection model and write it here")
    p.set_defaults(func=lambda a: importlib.import_module("qrnav_prob.bench.perception").run(a))
    return bsub
