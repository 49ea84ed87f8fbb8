"""`qrnav experiment kidnap`: Monte Carlo kidnap-recovery trials, our navigator beside the original.

Every trial is a kidnap trial: the robot is lifted during the mission, after
a random share of the route still to drive (``--kidnaps K`` lifts), and put
down anywhere; a trial that ends before its lift is counted apart and never
as a recovery. The headline is the success rate over kidnapped trials, for
ours and the original on the same plans, with Wilson 95% intervals. Per
navigator also: time from each put-down to the first sign read and to the
first right decision on a sure belief (relocalised), the distance driven,
wrong transitions, calibration. Raw rows go to DIR/trials.jsonl and
DIR/trials.csv, the summary to DIR/summary.json, pictures to DIR/*.png.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from qrnav_prob.config import require
from qrnav_prob.defaults import odometry_profile_names
from qrnav_prob.errors import QrnavError
from qrnav_prob.estimation import ESTIMATOR_NAMES
from qrnav_prob.mapfile import load_map, resolve_map_path
from qrnav_prob.navigation.decisions import POLICIES
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.profiles.odometry import load_odometry_profile
from qrnav_prob.settings import to_dict

from .engine import RunStats, run_cells
from .scenario import load_scenario
from .scorer import BINS, expected_calibration_error
from .trials import Cell

MAX_TRIALS = 100_000
MAX_WORKERS = 64


# -- the command line ---------------------------------------------------------------------------------
def cell_from_args(args) -> Cell:
    """The experiment's cell from `experiment kidnap` flags over its scenario; one-line errors for bad flags."""
    scenario = load_scenario(args.scenario) if args.scenario else load_scenario("kidnap")
    if args.map:
        load_map(args.map)  # a bad map is refused now, with its own one-line error
        scenario = dataclasses.replace(scenario, map=args.map)
    world, robot, kidnap = scenario.world, scenario.robot, scenario.kidnap
    if args.camera_profile:
        load_camera_profile(args.camera_profile)
        world = dataclasses.replace(world, camera_profile=args.camera_profile)
        robot = dataclasses.replace(robot, camera=dataclasses.replace(robot.camera, profile=args.camera_profile))
    if args.odometry_drift is not None:
        world = dataclasses.replace(world, odometry=_world_odometry(args.odometry_drift))
        robot = dataclasses.replace(robot, odometry_profile=_profile_arg(args.odometry_drift))
    if args.filter_drift is not None:
        robot = dataclasses.replace(robot, odometry_profile=_profile_arg(args.filter_drift))
    if args.camera:
        world = dataclasses.replace(world, camera=args.camera)
    if args.kidnaps is not None:
        require("--kidnaps", "value", args.kidnaps, 1 <= args.kidnaps <= 20, "must be 1..20")
        kidnap = dataclasses.replace(kidnap, kidnaps=args.kidnaps)
    if args.put_down:
        kidnap = dataclasses.replace(kidnap, put_down=args.put_down)
    if args.silent:
        kidnap = dataclasses.replace(kidnap, announced=False)
    if args.max_time is not None:
        if not (math.isfinite(args.max_time) and 0 < args.max_time <= 86400):
            raise QrnavError("--max-time", f"{args.max_time!r}: must be in (0, 86400] simulated seconds")
        scenario = dataclasses.replace(scenario, max_time_s=args.max_time)
    scenario = dataclasses.replace(scenario, world=world, robot=robot, kidnap=kidnap)
    names = args.estimator.split(",")
    for name in names:
        if name not in ESTIMATOR_NAMES:
            raise QrnavError("--estimator", f"unknown estimator '{name}' (one or more of {', '.join(ESTIMATOR_NAMES)},"
                                            " comma-separated)")
    if len(set(names)) != len(names):
        raise QrnavError("--estimator", f"'{args.estimator}' names an estimator twice")
    policies = args.policy.split(",")
    for name in policies:
        if name not in POLICIES:
            raise QrnavError("--policy", f"unknown policy '{name}' (one or more of {', '.join(POLICIES)}, "
                                         "comma-separated)")
    if len(set(policies)) != len(policies):
        raise QrnavError("--policy", f"'{args.policy}' names a policy twice")
    if args.exact_every < 0:
        raise QrnavError("--exact-every", f"must be >= 0, got {args.exact_every}")
    if not 0.02 <= args.exact_cell <= 1.0:
        raise QrnavError("--exact-cell", f"must be in [0.02, 1] m, got {args.exact_cell}")
    return Cell(scenario, tuple(names), tuple(policies), not args.no_baseline, args.exact_every, args.exact_cell)


def id_layout_cell(cell: Cell, out: Path) -> Cell:
    """The cell on the same map with each sign's payload given its node's id (``NODE:COMMAND``), same trials.

    The map file goes to ``out`` (the workers read it from there); no baseline (the original read commands only).
    """
    path = resolve_map_path(cell.scenario.map)
    data = yaml.safe_load(path.read_text())
    for sign in data["signs"]:
        sign["payload"] = f"{sign['node']}:{str(sign['payload']).split(':')[-1]}"
    data["name"] = f"{data['name']} (ids)"
    target = out / f"{path.stem}-ids.yaml"
    target.write_text(yaml.safe_dump(data, sort_keys=False))
    load_map(target)  # refused now if the ids made it invalid
    return dataclasses.replace(cell, scenario=dataclasses.replace(cell.scenario, map=str(target.resolve())),
                               estimators=cell.estimators[:1], baseline=False, exact_every=0)


def _is_name(value: str) -> bool:
    try:
        float(value)
        return False
    except ValueError:
        return True


def _drift(value: str):
    if _is_name(value):
        return value
    v = float(value)
    if not (math.isfinite(v) and 0.0 <= v <= 0.5):
        raise QrnavError("--odometry-drift", f"{value!r}: a fraction of distance in [0, 0.5] (0.05: 5%), or a "
                                             "profile name")
    return v


def _world_odometry(value: str) -> str:
    """A drift flag as the world (in any worker) loads it: a shipped profile's name, a fraction, or the
    absolute path of a profile YAML (its name alone would not be found there)."""
    drift = _drift(value)
    profile = load_odometry_profile(drift)  # a bad file is refused now, with its one-line error
    if not isinstance(drift, str):
        return str(drift)
    return profile.name if _is_shipped(drift) else str(Path(drift).resolve())


def _profile_arg(value: str) -> str:
    """A drift flag as what RobotConfig.odometry_profile takes: a shipped profile's name, or a YAML file (the
    user's own, or one written for a drift level no shipped profile has)."""
    drift = _drift(value)
    profile = load_odometry_profile(drift)
    if isinstance(drift, str) and not _is_shipped(drift):
        return str(Path(drift).resolve())
    return profile.name if _is_shipped(profile.name) else _write_profile(profile)


def _is_shipped(name: str) -> bool:
    return name in odometry_profile_names()


def _write_profile(profile) -> str:
    """A drift level no shipped profile has, as a profile file the workers can read."""
    path = Path(tempfile.gettempdir()) / f"qrnav-odometry-{profile.drift:g}.yaml"
    path.write_text(yaml.safe_dump(to_dict(profile)))
    return str(path)


def validate_run(args) -> None:
    require("--trials", "value", args.trials, 1 <= args.trials <= MAX_TRIALS, f"must be 1..{MAX_TRIALS}")
    require("--workers", "value", args.workers, 1 <= args.workers <= MAX_WORKERS, f"must be 1..{MAX_WORKERS}")
    require("--seed", "value", args.seed, 0 <= args.seed < 2**32, "must be in [0, 2^32)")
    require("--first-trial", "value", args.first_trial, args.first_trial >= 0, "must be >= 0")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise QrnavError("--out", f"cannot write to {out}: {exc.strerror}") from None


def run(args) -> int:
    validate_run(args)
    cell = cell_from_args(args)
    s = cell.scenario
    cells = {"kidnap": cell}
    if args.id_layout:
        cells["ids"] = id_layout_cell(cell, Path(args.out))
    print(f"qrnav experiment kidnap: map {s.map}, {args.trials} trials, seed {args.seed}, estimator "
          f"{','.join(cell.estimators)}, policy {','.join(cell.policies)}{' (and the id layout)' * args.id_layout}, "
          f"camera {s.world.camera} {s.world.camera_profile}, odometry "
          f"{s.world.odometry} (estimators assume {s.robot.odometry_profile}), {s.kidnap.kidnaps} kidnap(s) per trial, "
          f"put-down {s.kidnap.put_down} ({'announced' if s.kidnap.announced else 'silent'}), signs within "
          f"{s.world.sign_along_sigma_m:g} / {s.world.sign_across_sigma_m:g} m and {s.world.sign_yaw_sigma_deg:g} deg "
          f"of the map's -> {args.out}", flush=True)
    t0 = time.time()
    stats = RunStats()
    rows = run_cells(cells, args.trials, args.seed, args.first_trial, Path(args.out), args.workers,
                     args.scheduler, record_first=True, force=args.force, stats=stats, replays=args.record)
    summary = summarise_cell([r for r in rows if r["cell"] == "kidnap"], cell)
    if "ids" in cells:
        ids = [r for r in rows if r["cell"] == "ids"]
        summary["id_layout"] = {p: _public(summarise(ids, "ours", cell.estimators[0], p)) for p in cell.policies}
    summary.update({"map": s.map, "seed": args.seed, "trials": args.trials, "wall_time_s": round(time.time() - t0, 1),
                    "rows": len(rows), "resumed_rows": stats.rows_resumed,
                    "scheduler_overhead_pct": stats.scheduler_overhead_pct, "backend": stats.backend,
                    "interrupted": stats.interrupted, "environment": stats.environment,
                    "row_environments": stats.row_environments})
    out = Path(args.out)
    write_tables(rows, out)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print_table(summary)
    from .plots import plot_experiment  # matplotlib: a slow import only the pictures need

    pictures = plot_experiment(rows, load_map(s.map), out)
    print(f"  wrote {out / 'trials.csv'}, {out / 'trials.jsonl'}, {out / 'summary.json'}, "
          + ", ".join(str(p) for p in pictures))
    if stats.interrupted:
        print(f"qrnav: interrupted: {len(rows)} rows on disk in {out}; the same command resumes", file=sys.stderr)
    if args.json:
        print(json.dumps(summary))
    return 130 if stats.interrupted else 0


# -- summaries -----------------------------------------------------------------------------------------
def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return (0.0, 0.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def _median(values):
    return round(float(np.median(values)), 2) if values else None


def _pct(values, q):
    return round(float(np.percentile(values, q)), 2) if values else None


def summarise(rows: list[dict], navigator: str, estimator: str | None = None, policy: str | None = None) -> dict:
    rs = [r for r in rows if r["navigator"] == navigator and (estimator is None or r["estimator"] == estimator)
          and (policy is None or r.get("policy") == policy)]
    kidnapped = [r for r in rs if r["kidnapped"]]
    n, k = len(kidnapped), sum(r["success"] for r in kidnapped)
    lo, hi = wilson(k, n)
    put_downs = [p for r in kidnapped for p in r.get("put_downs", [])]
    reloc = [p["relocalise_s"] for p in put_downs if p.get("relocalise_s") is not None]
    first = [p["first_sighting_s"] for p in put_downs if p.get("first_sighting_s") is not None]
    dist = [p["relocalise_m"] for p in put_downs if p.get("relocalise_m") is not None]
    transitions = sum(r.get("transitions", 0) for r in kidnapped)
    wrong = sum(r.get("wrong_transitions", 0) for r in kidnapped)
    sure = sum(r.get("sure_decisions", 0) for r in kidnapped)
    sure_right = sum(r.get("sure_decisions_right", 0) for r in kidnapped)
    state_bins = np.sum([r["calibration_state_bins"] for r in kidnapped if "calibration_state_bins" in r], 0) \
        if kidnapped else np.zeros((BINS, 3))
    sign_bins = np.sum([r["calibration_sign_bins"] for r in kidnapped if "calibration_sign_bins" in r], 0) \
        if kidnapped else np.zeros((BINS, 3))
    rmse = [r["tracking_rmse_m"] for r in kidnapped if r.get("tracking_rmse_m") is not None]
    ece = expected_calibration_error(state_bins) if np.ndim(state_bins) == 2 else None
    return {
        "trials": len(rs), "kidnapped_trials": n, "unkidnapped_trials": len(rs) - n,
        "kidnapped_success_rate": round(k / n, 4) if n else None,
        "kidnapped_success_ci95": [round(lo, 4), round(hi, 4)],
        "success_rate_all_trials": round(sum(r["success"] for r in rs) / len(rs), 4) if rs else None,
        "transitions": transitions, "wrong_transitions": wrong,
        "wrong_per_1000_transitions": round(1000 * wrong / transitions, 2) if transitions else 0.0,
        "put_downs": len(put_downs), "relocalised": len(reloc),
        "median_first_sighting_s": _median(first), "median_relocalise_s": _median(reloc),
        "p95_relocalise_s": _pct(reloc, 95), "median_relocalise_m": _median(dist),
        "first_sighting_s": first, "relocalise_s": reloc,
        "calibration_ece": round(ece, 4) if ece is not None else None,
        "sign_calibration_ece": round(expected_calibration_error(sign_bins), 4)
        if np.ndim(sign_bins) == 2 and expected_calibration_error(sign_bins) is not None else None,
        "decision_accuracy_at_threshold": round(sure_right / sure, 5) if sure else None, "sure_decisions": sure,
        "collisions_per_trial": round(sum(r["collisions"] for r in kidnapped) / n, 3) if n else None,
        "tracking_rmse_m": round(float(np.median(rmse)), 4) if rmse else None,
        "update_cpu_ms_median": round(float(np.median([r["update_cpu_ms"] for r in kidnapped])), 4) if n else None,
        "policy_decision_ms_median": _median([r["policy_decision_ms_median"] for r in kidnapped
                                              if r.get("policy_decision_ms_median") is not None]),
        "policy_decision_ms_max": max([r["policy_decision_ms_max"] for r in kidnapped
                                       if r.get("policy_decision_ms_max") is not None], default=None),
        "outcomes": {o: sum(r["outcome"] == o for r in kidnapped) for o in sorted({r["outcome"] for r in kidnapped})},
    }


def summarise_cell(rows: list[dict], cell: Cell) -> dict:
    """The cell's summary: the headline for its first estimator under the default policy (active) if it ran, else
    its first policy; per estimator (that policy) and per policy (the first estimator); the original's."""
    s = cell.scenario
    head_policy = "active" if "active" in cell.policies else cell.policies[0]
    per_estimator = {name: summarise(rows, "ours", name, head_policy) for name in cell.estimators}
    per_policy = {p: summarise(rows, "ours", cell.estimators[0], p) for p in cell.policies}
    ours = per_estimator[cell.estimators[0]]
    base = summarise(rows, "baseline") if cell.baseline else None
    head = {k: ours[k] for k in ("kidnapped_success_rate", "kidnapped_success_ci95", "kidnapped_trials",
                                 "unkidnapped_trials", "wrong_per_1000_transitions", "median_first_sighting_s",
                                 "median_relocalise_s", "p95_relocalise_s", "median_relocalise_m", "calibration_ece",
                                 "decision_accuracy_at_threshold")}
    exact = [r["exact_relocalise_s"] for r in rows if r.get("exact_relocalise_s") is not None]
    return {**head, "baseline_kidnapped_success_rate": base["kidnapped_success_rate"] if base else None,
            "baseline_kidnapped_success_ci95": base["kidnapped_success_ci95"] if base else None,
            "camera": s.world.camera, "camera_profile": s.world.camera_profile,
            "odometry_drift": load_odometry_profile(_world_drift(s.world.odometry)).drift,
            "filter_odometry_profile": s.robot.odometry_profile, "kidnaps_per_trial": s.kidnap.kidnaps,
            "put_down": s.kidnap.put_down, "announced": s.kidnap.announced, "estimator": ",".join(cell.estimators),
            "sign_placement_sigma": {"along_m": s.world.sign_along_sigma_m, "across_m": s.world.sign_across_sigma_m,
                                     "yaw_deg": s.world.sign_yaw_sigma_deg},
            "exact_median_relocalise_s": _median(exact),
            "policy": head_policy, "ours": _public(ours), "baseline": _public(base) if base else None,
            "estimators": {k: _public(v) for k, v in per_estimator.items()},
            "policies": {k: _public(v) for k, v in per_policy.items()},
            "relocalise_speedup_active_vs_passive": _speedup(per_policy)}


def _speedup(per_policy: dict) -> float | None:
    """passive's median time to relocalise over active's, on the same trials."""
    if not {"active", "passive"} <= per_policy.keys():
        return None
    a, p = per_policy["active"]["median_relocalise_s"], per_policy["passive"]["median_relocalise_s"]
    return round(p / a, 2) if a and p else None


def _world_drift(value: str):
    return value if _is_name(value) else float(value)


def _public(s: dict) -> dict:
    """A summary without its raw lists (those are in the rows)."""
    return {k: v for k, v in s.items() if k not in ("first_sighting_s", "relocalise_s")}


def write_tables(rows: list[dict], out: Path) -> None:
    """The merged table of every trial's rows: trials.jsonl, trials.csv (lists and dicts as JSON), and
    trials.parquet when pyarrow is installed."""
    public = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    tmp = out / "trials.jsonl.tmp"
    with open(tmp, "w") as f:
        for r in public:
            f.write(json.dumps(r) + "\n")
    tmp.replace(out / "trials.jsonl")
    if not public:
        return
    try:
        import pyarrow  # pyarrow: optional, for the Parquet table
        import pyarrow.parquet as pq  # pyarrow

        flat = [{k: json.dumps(v) if isinstance(v, list | dict) else v for k, v in r.items()} for r in public]
        pq.write_table(pyarrow.Table.from_pylist(flat), out / "trials.parquet")
    except ImportError:
        pass
    with open(out / "trials.csv", "w", newline="") as f:
        fields = list(dict.fromkeys(k for r in public for k in r))
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in public:
            w.writerow({k: json.dumps(v) if isinstance(v, list | dict) else v for k, v in r.items()})


def print_table(summary: dict) -> None:
    columns = [(f"qrnav_prob ({name}, {summary['policy']})", s) for name, s in summary["estimators"].items()]
    columns += [(f"qrnav_prob ({p})", s) for p, s in summary["policies"].items() if p != summary["policy"]]
    columns += [(f"ids layout ({p})", s) for p, s in summary.get("id_layout", {}).items()]
    if summary["baseline"]:
        columns.append(("original (baseline)", summary["baseline"]))

    def ci(s):
        rate = s["kidnapped_success_rate"]
        return "n/a" if rate is None else \
            f"{rate:.3f} [{s['kidnapped_success_ci95'][0]:.3f}, {s['kidnapped_success_ci95'][1]:.3f}]"

    rows = [("kidnapped success rate", ci),
            ("kidnapped / unkidnapped trials", lambda s: f"{s['kidnapped_trials']} / {s['unkidnapped_trials']}"),
            ("wrong per 1000 transitions", lambda s: f"{s['wrong_per_1000_transitions']:.2f}"),
            ("relocalised put-downs", lambda s: f"{s['relocalised']} / {s['put_downs']}"),
            ("median first sign read [s]", lambda s: f"{s['median_first_sighting_s']}"),
            ("median / p95 relocalise [s]", lambda s: f"{s['median_relocalise_s']} / {s['p95_relocalise_s']}"),
            ("median distance to relocalise [m]", lambda s: f"{s['median_relocalise_m']}"),
            ("calibration ECE", lambda s: f"{s['calibration_ece']}"),
            ("sure decisions right", lambda s: f"{s['decision_accuracy_at_threshold']}"),
            ("collisions / trial", lambda s: f"{s['collisions_per_trial']}"),
            ("update CPU [ms] (median)", lambda s: f"{s['update_cpu_ms_median']}")]
    print(file=sys.stderr)
    print("\n  " + f"{'':36}" + "".join(f" {title:>30}" for title, _ in columns))
    for name, fmt in rows:
        print(f"  {name:36}" + "".join(f" {fmt(s):>30}" for _, s in columns))
    for title, s in columns:
        print(f"  outcomes, {title}: {s['outcomes']}")
