"""`qrnav bench ...` subcommands."""

from __future__ import annotations


def add_bench_parser(sub) -> None:
    b = sub.add_parser("bench", help="benchmarks (figures beside a same-run baseline)")
    bsub = b.add_subparsers(dest="bench_command", required=True, parser_class=type(b))
    e = bsub.add_parser("estimator", help="particle filter updates/s vs a per-particle loop and the exact filter")
    e.add_argument("--json", action="store_true", help="last line: one JSON object")
    e.add_argument("--seed", type=int, default=1)
    e.add_argument("--map", default="diem")
    e.add_argument("--tv-seeds", type=int, default=8, metavar="N",
                   help="PF seeds per drive in the total-variation part (0: skip it; it takes ~1.5 min)")
    e.add_argument("--tv-cell", type=float, default=0.05, metavar="M",
                   help="the reference grid's cells [m] (0.025: finer, ~6x slower)")
    e.set_defaults(func=lambda a: __import__("qrnav_prob.bench.estimator", fromlist=["run"]).run(a))
    p = bsub.add_parser("perception", help="decode rate vs distance/yaw for each backend, latency, pose error")
    p.add_argument("--json", action="store_true", help="last line: one JSON object")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--frames", type=int, default=20, help="frames per (distance, yaw) cell")
    p.add_argument("--quick", action="store_true", help="a coarser grid, for a smoke run")
    p.add_argument("--fit", metavar="JSON", help="also fit the analytic sighting model and write it here")
    p.set_defaults(func=lambda a: __import__("qrnav_prob.bench.perception", fromlist=["run"]).run(a))
