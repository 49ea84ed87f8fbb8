"""`qrnav bench grid-convergence`: where the exact grid filter's own error ends, in cell size.

The reference test's drive (tests/estimation/test_particle_filter.py, `test_pf_agrees_with_the_reference`):
from a global belief, a look at a sign, into its node and 60% on toward the next one, with the particle
filter (2000 and 20000 particles) and grid filters of several cell sizes fed the same odometry and sightings.
Each one's total variation from the finest grid, at every sighting: a grid's error that shrinks as its
cells do is resolution, and the particle filter within the finest grid's own distance from the next finer
one is not biased at that resolution.
"""

from __future__ import annotations

import json
import time

import numpy as np

from qrnav_prob.config import require
from qrnav_prob.estimation import make_estimator
from qrnav_prob.mapfile import load_map

from ..scripted import ScriptedRobot
from .estimator import _tv_series


def _drive(model, seed: int):
    node, heading = model.arrival_states()[5]
    x, y = model.approach_point(node, heading)
    robot = ScriptedRobot((x, y, model.heading_yaw(heading)), model, np.random.default_rng(seed))
    cx, cy = model.nodes[node].centre
    onward = next(h for h in (heading.turned(1), heading.turned(-1), heading) if model.neighbour(node, h))
    fx, fy = model.nodes[model.neighbour(node, onward)].centre
    yield from robot.look(1)
    yield from robot.drive_to(cx, cy)
    yield from robot.drive_to(cx + 0.6 * (fx - cx), cy + 0.6 * (fy - cy))


def run(args) -> int:
    cells = sorted({float(c) for c in args.cells.split(",")}, reverse=True)
    require("bench grid-convergence", "--cells", args.cells, len(cells) >= 2 and all(0.02 <= c <= 0.2 for c in cells),
            "at least two cell sizes in [0.02, 0.2] m")
    model = load_map(args.map)
    ests = {"pf": make_estimator("pf", model, np.random.default_rng(4)),
            "pf20000": make_estimator("pf", model, np.random.default_rng(40), n_particles=20000)}
    ests.update({f"grid_{c}": make_estimator("exact", model, np.random.default_rng(4), cell_m=c) for c in cells[:-1]})
    ests["reference"] = make_estimator("exact", model, np.random.default_rng(4), cell_m=cells[-1])
    print(f"qrnav bench grid-convergence: {model.name}, cells {', '.join(map(str, cells))} m; total variation of "
          f"each from the {cells[-1]} m grid at every sighting", flush=True)
    t0 = time.perf_counter()
    tv = _tv_series(ests, _drive(model, 44))
    summary = {"map": model.name, "cells_m": cells, "sightings": len(tv["pf"]),
               "wall_s": round(time.perf_counter() - t0, 1), "max_tv": {}, "final_tv": {}, "final_top": {}}
    for name, est in ests.items():
        b = est.belief()
        top = f"{b.node}/{b.heading} {b.probability:.3f}"
        summary["final_top"][name if name in tv else f"grid_{cells[-1]}"] = top
        if name in tv:
            summary["max_tv"][name], summary["final_tv"][name] = round(max(tv[name]), 3), round(tv[name][-1], 3)
            print(f"  {name:<10} max {max(tv[name]):.3f}  final {tv[name][-1]:.3f}  (ends at {top})")
        else:
            print(f"  grid_{cells[-1]:<5} the reference (ends at {top})")
    if args.json:
        print(json.dumps(summary))
    return 0
