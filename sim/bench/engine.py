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
from ..mission import untimed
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

    identical = [untimed(r) for r in rows[1]] == [untimed(r) for r in rows[args.workers]]
    speedup = walls[1] / walls[args.workers]
    print(f"  {args.workers} workers / 1 worker: {speedup:.2f}x faster on the same trials; rows identical: {identical}")
    # the same trials' CPU inside the trials, summed over workers: more of it with every core busy is the machine
    # (shared caches, clock), not the engine; the engine's share is the rest of the wall time
    compute = {w: stats[w].compute_s for w in walls}
    slowdown = compute[args.workers] / compute[1]
    ideal = compute[args.workers] / args.workers
    print(f"  trial CPU: {compute[1]:.1f} s in one worker, {compute[args.workers]:.1f} s over {args.workers} "
          f"({slowdown:.2f}x: each trial is slower with every core busy); at that cost {args.workers} workers "
          f"could take {ideal:.1f} s, the engine took {walls[args.workers]:.1f} s (startup, scheduling, the last "
          f"batch: {100 * (walls[args.workers] / ideal - 1):.0f}% more)")
    summary = {"trials": args.trials, "map": args.map, "seed": args.seed, "workers": args.workers,
               "wall_s_1": round(walls[1], 2), f"wall_s_{args.workers}": round(walls[args.workers], 2),
               "speedup": round(speedup, 3), "rows_identical": identical,
               "scheduler_overhead_pct": stats[args.workers].scheduler_overhead_pct,
               "trial_cpu_s_1": round(compute[1], 2), f"trial_cpu_s_{args.workers}": round(compute[args.workers], 2),
               "trial_cpu_slowdown": round(slowdown, 3),
               "engine_loss_pct": round(100 * (walls[args.workers] / ideal - 1), 1)}
    if args.json:
        print(json.dumps(summary))
    return 0 if identical else 1
