"""The CPU a few kidnap trials take in a checkout, with a digest of their rows: one half of a paired comparison.

    python tools/trial_cpu.py [--tree DIR] --first 1 --last 13 --map diem --seed 2

This machine's speed moves by up to 2x within the hour and its two cores differ, so a before / after figure of
the simulator's cost is taken paired: the tree before (a ``git worktree``) and this one run at once, each
pinned to its own core, then again with the cores swapped; the code's ratio is old / new on the same core.

    git worktree add /tmp/before <commit>
    taskset -c 0 python tools/trial_cpu.py --tree /tmp/before & taskset -c 1 python tools/trial_cpu.py; wait
    # ... and again with taskset -c 1 / -c 0

Trial ``first - 1`` runs first, untimed (imports, the map's rasters and the compiled kernels' caches); the
rest are timed with ``time.process_time`` around ``sim.trials.trial_rows`` (ours with the particle filter and
the active policy, and the original system, as ``qrnav experiment kidnap`` runs them). The digest is of the
rows without their timing fields: equal digests, equal rows.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", type=Path, default=Path(__file__).resolve().parents[1],
                    help="the checkout whose code runs (default: this one)")
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--last", type=int, default=13, help="one past the last trial")
    ap.add_argument("--map", default="diem")
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args(argv)
    if not 1 <= args.first < args.last:
        ap.error(f"--first {args.first} / --last {args.last}: need 1 <= first < last")
    if not (args.tree / "qrnav_prob" / "__init__.py").is_file():
        ap.error(f"--tree {args.tree}: not a qrnav_prob checkout (no qrnav_prob/__init__.py)")
    sys.path.insert(0, str(args.tree.resolve()))
    import qrnav_prob
    from sim.mission import untimed
    from sim.scenario import load_scenario
    from sim.trials import Cell, trial_rows

    cell = Cell(dataclasses.replace(load_scenario("kidnap"), map=args.map), ("pf",), ("active",), baseline=True)
    trial_rows(cell, args.seed, args.first - 1)
    t0 = time.process_time()
    rows = [r for i in range(args.first, args.last) for r in trial_rows(cell, args.seed, i)]
    cpu = time.process_time() - t0
    digest = hashlib.sha256(json.dumps([untimed(r) for r in rows], sort_keys=True, default=str).encode())
    print(json.dumps({"tree": str(Path(qrnav_prob.__file__).parents[1]), "map": args.map, "seed": args.seed,
                      "trials": [args.first, args.last], "rows": len(rows), "cpu_s": round(cpu, 2),
                      "rows_digest": digest.hexdigest()[:16]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
