"""A trial's rows, as a pure function of (cell, seed, trial index): what every backend of the engine runs."""

from __future__ import annotations

from dataclasses import dataclass

from qrnav_prob.mapfile import load_map

from .mission import TrialResult, run_trial, with_estimator
from .scenario import Scenario, plan_trial


@dataclass(frozen=True)
class Cell:
    """One configuration of an experiment: a scenario and what runs on it."""

    scenario: Scenario
    estimators: tuple[str, ...] = ("pf",)
    policies: tuple[str, ...] = ("active",)
    baseline: bool = True
    exact_every: int = 0  # the exact filter as a shadow on every k-th trial (0: never)
    exact_cell_m: float = 0.1


_MAPS: dict = {}  # per process: the map and its rasters are built once


def cell_map(cell: Cell):
    key = cell.scenario.map
    if key not in _MAPS:
        _MAPS[key] = load_map(key)
    return _MAPS[key]


def trial_rows(cell: Cell, seed: int, index: int, record: bool = False, replay: bool = False) -> list[dict]:
    """The rows of trial ``index``: one per (policy, estimator) of ours, and the original's. A function of its
    arguments. ``record``: the first run's trajectory and particles (for pictures); ``replay``: every run of ours
    keeps its replay (``_replay``)."""
    model = cell_map(cell)
    plan = plan_trial(model, cell.scenario, seed, index)
    rows = []
    runs = [("ours", kind, policy) for policy in cell.policies for kind in cell.estimators] + \
        ([("baseline", "deadreckoning", None)] if cell.baseline else [])
    for k, (navigator, kind, policy) in enumerate(runs):
        scenario = with_estimator(cell.scenario, kind, policy) if navigator == "ours" else cell.scenario
        shadow = bool(cell.exact_every) and index % cell.exact_every == 0 and k == 0
        keep = (record and k == 0) or (replay and navigator == "ours")
        res = _guarded(model, scenario, plan, navigator, keep, shadow, cell.exact_cell_m)
        row = res.row()
        if record and k == 0:
            row["_trajectory"] = res.trajectory
            row["_particles"] = {key: v.tolist() for key, v in res.particles_at.items() if v is not None}
        if replay and res.replay is not None:
            row["_replay"] = res.replay
        rows.append(row)
    return rows


def _guarded(model, scenario, plan, navigator, record, shadow, cell_m) -> TrialResult:
    """A trial that raises is a failed trial with its error recorded, not a lost experiment."""
    try:
        return run_trial(model, scenario, plan, navigator, record=record, exact_shadow=shadow, exact_cell_m=cell_m)
    except Exception as exc:  # noqa: BLE001 (recorded in the row; the run goes on)
        r = TrialResult(model.name, plan.index, plan.seed, navigator, scenario.robot.estimator.kind
                        if navigator == "ours" else "deadreckoning", f"{plan.start[0]}/{plan.start[1].name}",
                        scenario.world.camera, scenario.world.camera_profile, scenario.world.odometry,
                        scenario.robot.odometry_profile, len(plan.kidnaps),
                        scenario.robot.navigator.policy if navigator == "ours" else "original")
        r.outcome = f"error: {type(exc).__name__}: {exc}"
        return r
