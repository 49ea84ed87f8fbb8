"""`qrnav bench engine`: the experiment engine's scaling, one worker beside two, on the same trials.

Both runs compute the same rows (checked); the figures are wall seconds, their ratio, and the share of the
two-worker run spent outside trials (``scheduler_overhead_pct``).
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time
from pathlib import Path

from qrnav_prob.config import require

from ..engine import RunStats, run_cells
from ..mission import TIMING_KEYS
from ..scenario import load_scenario
from ..trials import Cell


def run(args) -> int:
    require("bench engine", "--trials", args.trials, 2 <= args.trials <= 10000, "must be 2..10000")
    scenario = dataclasses.replace(load_scenario("kidnap"), map=args.map)
    cells = {"kidnap": Cell(scenario, ("pf",), ("active",), baseline=True)}
    print(f"qrnav bench engine: {args.trials} {args.map} trials (ours and the original), seed {args.seed}: one "
          f"worker, then a LocalCluster of {args.workers}", flush=True)
    walls, rows, stats = {}, {}, {}
    with tempfile.TemporaryDirectory(prefix="qrnav-bench-engine-") as tmp:
        for workers in (1, args.workers):
            s = RunStats()
            t0 = time.perf_counter()
            rows[workers] = run_cells(cells, args.trials, args.seed, 0, Path(tmp) / f"w{workers}", workers,
                                      progress=False, stats=s)
            walls[workers] = time.perf_counter() - t0
            stats[workers] = s
            print(f"  {workers} worker(s): {walls[workers]:.1f} s wall, {len(rows[workers])} rows, "
                  f"overhead {s.scheduler_overhead_pct:.2f}% of trial time", flush=True)

    def same(r):
        return [{k: v for k, v in row.items() if k not in TIMING_KEYS} for row in r]

    identical = same(rows[1]) == same(rows[args.workers])
    speedup = walls[1] / walls[args.workers]
    print(f"  {args.workers} workers / 1 worker: {speedup:.2f}x faster on the same trials; rows identical: {identical}")
    summary = {"trials": args.trials, "map": args.map, "seed": args.seed, "workers": args.workers,
               "wall_s_1": round(walls[1], 2), f"wall_s_{args.workers}": round(walls[args.workers], 2),
               "speedup": round(speedup, 3), "rows_identical": identical,
               "scheduler_overhead_pct": stats[args.workers].scheduler_overhead_pct}
    if args.json:
        print(json.dumps(summary))
    return 0 if identical else 1
