"""`qrnav experiment sweep SWEEP.yaml`: experiment cells over a grid (or a list), on the same trials, one table.

The sweep file::

    trials: 100            # per cell
    seed: 1                # the same plans in every cell: paired comparisons
    base:                  # flags every cell shares (the names of `experiment kidnap`'s flags)
      camera_profile: tb4-720p
    grid:                  # the cells are the product of these axes
      map: [diem, grid3]
      odometry_drift: [0.02, 0.05, 0.10]
      estimator: [pf, fg]
    cells:                 # and/or an explicit list
      - {map: diem, policy: passive}

Axis names are the flags of ``qrnav experiment kidnap`` with underscores
(``map``, ``scenario``, ``estimator``, ``policy``, ``camera_profile``,
``odometry_drift``, ``filter_drift``, ``camera``, ``kidnaps``, ``put_down``,
``silent``, ``max_time``, ``no_baseline``, ``exact_every``, ``exact_cell``),
plus ``threshold`` (the navigator's confidence threshold), ``particles`` (the
particle filter's count), any ``robot.<dotted.path>`` of the robot's
configuration tree and any ``world.<name>`` of the simulated world's. Every
cell runs on the experiment engine (Dask); rows carry ``cell``, and each swept
axis as a column.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import re
import sys
import time
from pathlib import Path

from qrnav_prob.config import Node, load_yaml, suggest
from qrnav_prob.errors import ConfigError, QrnavError
from qrnav_prob.settings import override

from .cli import add_cell_flags
from .engine import RunStats, run_cells
from .experiment import MAX_TRIALS, cell_from_args, summarise_cell, validate_run, write_tables
from .trials import Cell

EXTRA_AXES = {"threshold": "navigator.confidence_threshold", "particles": "estimator.pf.n_particles"}
NOT_AXES = {"id_layout"}  # a second cell per cell in `experiment kidnap`; a sweep lists its maps instead
MAX_CELLS = 1000


@dataclasses.dataclass
class Sweep:
    trials: int
    seed: int
    cells: dict[str, Cell]
    axes: dict[str, dict]  # cell name -> its axis values


def _flag_defaults() -> dict:
    """`experiment kidnap`'s cell flags and their defaults (the flags are defined once, with the command line)."""
    p = argparse.ArgumentParser(add_help=False)
    add_cell_flags(p)
    return {k: v for k, v in vars(p.parse_args([])).items() if k not in NOT_AXES}


def load_sweep(path: str) -> Sweep:
    """The sweep file's cells, each checked as `experiment kidnap` would check its flags; one-line errors."""
    root = Node(load_yaml(path), str(path), "")
    top = root.mapping(optional=["trials", "seed", "base", "grid", "cells", "description"])
    trials = top["trials"].integer(minimum=1) if "trials" in top else 100
    if trials > MAX_TRIALS:
        top["trials"].fail(f"{trials}: at most {MAX_TRIALS}")
    seed = top["seed"].integer(minimum=0) if "seed" in top else 1
    base = _axis_values(top["base"]) if "base" in top else {}
    combos: list[dict] = []
    if "grid" in top:
        grid = {k: [v.value for v in node.sequence()] if isinstance(node.value, list) else [node.value]
                for k, node in top["grid"].items()}
        for key, values in grid.items():
            if not values:
                top["grid"].child(key).fail("an axis needs at least one value")
            _check_axis(top["grid"].child(key), key)
        combos += [dict(zip(grid, values, strict=True)) for values in itertools.product(*grid.values())]
    if "cells" in top:
        combos += [_axis_values(node) for node in top["cells"].sequence()]
    if not combos:
        root.fail("a sweep needs 'grid' or 'cells'")
    if len(combos) > MAX_CELLS:
        root.fail(f"{len(combos)} cells: at most {MAX_CELLS}")
    defaults = _flag_defaults()
    cells, axes = {}, {}
    for combo in combos:
        values = {**base, **combo}
        name = cell_name(combo)
        if name in cells:
            root.fail(f"cell {name} appears twice")
        try:
            cells[name] = make_cell(values, defaults)
        except QrnavError as exc:
            raise ConfigError(f"{path}: cell {name}", str(exc)) from None
        axes[name] = combo
    return Sweep(trials, seed, cells, axes)


def _axis_values(node: Node) -> dict:
    values = {}
    for key, child in node.items():
        _check_axis(child, key)
        values[key] = child.value
    return values


def _check_axis(node: Node, key: str) -> None:
    valid = list(_flag_defaults()) + list(EXTRA_AXES)
    if key not in valid and not key.startswith(("robot.", "world.")):
        node.fail(f"unknown axis '{key}'{suggest(key, valid)} (or robot.<dotted.path>, world.<name>)")


def make_cell(values: dict, defaults: dict) -> Cell:
    """A cell from axis values: `experiment kidnap`'s flags, then the extra, robot.* and world.* overrides."""
    args = argparse.Namespace(**defaults)
    robot_overrides, world_overrides = {}, {}
    for key, value in values.items():
        if key in EXTRA_AXES:
            robot_overrides[EXTRA_AXES[key]] = value
        elif key.startswith("robot."):
            robot_overrides[key[len("robot."):]] = value
        elif key.startswith("world."):
            world_overrides[key[len("world."):]] = value
        else:
            setattr(args, key, _as_flag(key, value))
    cell = cell_from_args(args)
    if robot_overrides or world_overrides:
        scenario = cell.scenario
        scenario = dataclasses.replace(scenario, robot=override(scenario.robot, robot_overrides),
                                       world=override(scenario.world, world_overrides))
        cell = dataclasses.replace(cell, scenario=scenario)
    return cell


def _as_flag(key: str, value):
    """A YAML value as the command line would have given it (drifts and lists of estimators as text)."""
    if key in ("odometry_drift", "filter_drift") and value is not None:
        return str(value)
    if key in ("estimator", "policy") and isinstance(value, list):
        return ",".join(str(v) for v in value)
    return value


def cell_name(combo: dict) -> str:
    """A file-safe name from a cell's axis values: map-diem_odometry_drift-0.05."""
    parts = [f"{k}-{v}" for k, v in combo.items()]
    return re.sub(r"[^A-Za-z0-9._=-]+", "+", "_".join(parts)) or "cell"


def run(args) -> int:
    sweep = load_sweep(args.sweep)
    args.trials, args.seed, args.first_trial = sweep.trials, sweep.seed, 0
    validate_run(args)
    out = Path(args.out)
    print(f"qrnav experiment sweep {args.sweep}: {len(sweep.cells)} cells x {sweep.trials} trials, seed {sweep.seed} "
          f"-> {out}", flush=True)
    t0 = time.time()
    stats = RunStats()
    rows = run_cells(sweep.cells, sweep.trials, sweep.seed, 0, out, args.workers, args.scheduler,
                     record_first=False, force=args.force, stats=stats, replays=args.record)
    for r in rows:
        for key, value in sweep.axes[r["cell"]].items():
            r.setdefault(f"axis_{key}", value if not isinstance(value, list) else ",".join(map(str, value)))
    summary = {name: {"axes": sweep.axes[name], **summarise_cell([r for r in rows if r["cell"] == name], cell)}
               for name, cell in sweep.cells.items()}
    write_tables(rows, out)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    from .plots import plot_sweep  # matplotlib: a slow import only the pictures need

    pictures = plot_sweep(rows, sweep.axes, summary, out)
    print(f"  {len(rows)} rows ({stats.rows_resumed} resumed) in {time.time() - t0:.0f} s; scheduler overhead "
          f"{stats.scheduler_overhead_pct:.2f}% of trial CPU; wrote {out / 'trials.csv'}, {out / 'summary.json'}"
          + "".join(f", {p}" for p in pictures), flush=True)
    for name, s in summary.items():
        print(f"  {name}: kidnapped success {s['kidnapped_success_rate']} {s['kidnapped_success_ci95']}, "
              f"relocalise median {s['median_relocalise_s']} s")
    if stats.interrupted:
        print(f"qrnav: interrupted: {len(rows)} rows on disk in {out}; the same command resumes", file=sys.stderr)
    if args.json:
        print(json.dumps({"cells": len(sweep.cells), "rows": len(rows), "resumed_rows": stats.rows_resumed,
                          "scheduler_overhead_pct": stats.scheduler_overhead_pct, "backend": stats.backend,
                          "interrupted": stats.interrupted, "wall_time_s": round(time.time() - t0, 1),
                          "environment": stats.environment, "row_environments": stats.row_environments,
                          "summary": {k: {kk: vv for kk, vv in v.items() if kk not in ("ours", "baseline",
                                                                                       "estimators", "policies")}
                                      for k, v in summary.items()}}))
    return 130 if stats.interrupted else 0
