"""`qrnav experiment kidnap`: Monte Carlo kidnap-recovery trials, our navigator beside the original.

Per trial (seeded from --seed and the trial index): a start arrival, a lift
time, a put-down pose (random free-space pose and heading, or a random
approach point), the same for both navigators. Raw rows go to DIR/trials.csv
and DIR/trials.jsonl, the summary to DIR/summary.json, pictures to DIR/*.png.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qrnav_prob.errors import QrnavError
from qrnav_prob.estimation import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES
from qrnav_prob.mapfile import load_map

from .kinematics import OdometryNoise
from .mission import KidnapPlan, TrialResult, run_trial
from .world import SimWorld, WorldConfig


@dataclass(frozen=True)
class ExperimentSpec:
    map_path: str
    trials: int
    seed: int
    workers: int
    out: str
    estimator: str = DEFAULT_ESTIMATOR  # one name, or several comma-separated: every one runs the same trials
    put_down: str = "free"  # free | approach
    announced: bool = True
    camera: str = "analytic"
    exact_every: int = 0  # run the exact filter as a shadow on every k-th trial (0: never)
    baseline: bool = True
    max_time_s: float = 900.0
    odometry_noise_scale: float = 1.0
    exact_cell_m: float = 0.1  # the exact shadow's cells (0.05 m: 4x the cost, no close-range grid error)
    first_trial: int = 0  # trials first_trial .. first_trial + trials - 1 (their seeds follow the index)

    @property
    def estimators(self) -> list[str]:
        return self.estimator.split(",")


def trial_plan(model, spec: ExperimentSpec, index: int):
    rng = np.random.default_rng([spec.seed, index])
    states = model.arrival_states()
    start = states[int(rng.integers(len(states)))]
    lift_time = float(rng.uniform(20.0, 90.0))
    world = SimWorld(model, WorldConfig(static_obstacles=0, moving_obstacles=0), rng, (0.0, 0.0, 0.0))
    if spec.put_down == "approach":
        node, heading = states[int(rng.integers(len(states)))]
        x, y = model.approach_point(node, heading)
        pose = (x, y, float(rng.uniform(-math.pi, math.pi)))
    else:
        pose = tuple(float(v) for v in world.random_free_pose(rng))
    return start, KidnapPlan(lift_time, float(rng.uniform(3.0, 8.0)), pose, spec.announced)


_MAPS: dict = {}  # per worker process: the map and its line-of-sight rasters are built once


def _one(args):
    spec, index = args
    model = _MAPS.get(spec.map_path) or _MAPS.setdefault(spec.map_path, load_map(spec.map_path))
    start, kidnap = trial_plan(model, spec, index)
    n = OdometryNoise()
    wc = WorldConfig(camera=spec.camera, odometry=OdometryNoise(n.trans_fraction * spec.odometry_noise_scale,
                                                                n.rot_fraction * spec.odometry_noise_scale,
                                                                n.rot_per_m * spec.odometry_noise_scale))
    seed = int(np.random.default_rng([spec.seed, index, 7]).integers(2**31))
    rows = []
    first = index == spec.first_trial  # its trajectory and particles are drawn
    for k, name in enumerate(spec.estimators):
        rows.append(_guarded(model, seed, start, kidnap, "ours", name, wc, spec, record=first and k == 0,
                             exact_shadow=bool(spec.exact_every) and index % spec.exact_every == 0 and k == 0,
                             exact_cell_m=spec.exact_cell_m))
    if spec.baseline:
        rows.append(_guarded(model, seed, start, kidnap, "baseline", "deadreckoning", wc, spec, record=first))
    out = []
    for r in rows:
        d = r.row()
        d["trial"] = index
        out.append((d, (r.trajectory, r.particles_at) if first else None))
    return out


def _guarded(model, seed, start, kidnap, navigator, estimator, wc, spec, **kw):
    """A trial that raises is a failed trial with its error recorded, not a lost experiment."""
    try:
        return run_trial(model, seed, start, kidnap, navigator, estimator, wc, max_time_s=spec.max_time_s, **kw)
    except Exception as exc:  # noqa: BLE001 (recorded in the row; the run goes on)
        r = TrialResult(model.name, seed, navigator, estimator, f"{start[0]}/{start[1].name}", kidnap.lift_time_s,
                        list(kidnap.put_down), kidnap.announced)
        r.outcome = f"error: {type(exc).__name__}: {exc}"
        return r


def validate(args) -> ExperimentSpec:
    try:
        load_map(args.map)
    except QrnavError:
        raise
    if args.trials <= 0:
        raise QrnavError("--trials", f"must be > 0, got {args.trials}")
    if args.workers <= 0:
        raise QrnavError("--workers", f"must be > 0, got {args.workers}")
    if args.odometry_noise < 0:
        raise QrnavError("--odometry-noise", f"must be >= 0, got {args.odometry_noise}")
    if not 0.02 <= args.exact_cell <= 1.0:
        raise QrnavError("--exact-cell", f"must be in [0.02, 1] m, got {args.exact_cell}")
    if args.first_trial < 0:
        raise QrnavError("--first-trial", f"must be >= 0, got {args.first_trial}")
    names = args.estimator.split(",")
    for name in names:
        if name not in ESTIMATOR_NAMES:
            raise QrnavError("--estimator", f"unknown estimator '{name}' (one or more of {', '.join(ESTIMATOR_NAMES)},"
                             " comma-separated)")
    if len(set(names)) != len(names):
        raise QrnavError("--estimator", f"'{args.estimator}' names an estimator twice")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise QrnavError("--out", f"cannot write to {out}: {exc.strerror}") from None
    return ExperimentSpec(str(args.map), args.trials, args.seed, args.workers, str(out), args.estimator,
                          args.put_down, not args.silent, args.camera, args.exact_every, not args.no_baseline,
                          args.max_time, args.odometry_noise, args.exact_cell, args.first_trial)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    if n == 0:
        return (0.0, 0.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def summarise(rows: list[dict], navigator: str, estimator: str | None = None) -> dict:
    rs = [r for r in rows if r["navigator"] == navigator and (estimator is None or r["estimator"] == estimator)]
    n = len(rs)
    k = sum(r["success"] for r in rs)
    reloc = [r["relocalise_s"] for r in rs if r["relocalise_s"] is not None]
    transitions = sum(r["transitions"] for r in rs)
    wrong = sum(r["wrong_transitions"] for r in rs)
    lo, hi = wilson(k, n)
    rmse = [r["tracking_rmse_m"] for r in rs if r["tracking_rmse_m"] is not None]
    return {
        "trials": n, "success_rate": round(k / n, 4) if n else 0.0, "success_ci95": [round(lo, 4), round(hi, 4)],
        "wrong_transitions": wrong, "transitions": transitions,
        "wrong_per_1000_transitions": round(1000 * wrong / transitions, 2) if transitions else 0.0,
        "wrong_transitions_per_trial": round(wrong / n, 4) if n else 0.0,
        "relocalised": len(reloc), "median_relocalise_s": round(float(np.median(reloc)), 2) if reloc else None,
        "p95_relocalise_s": round(float(np.percentile(reloc, 95)), 2) if reloc else None,
        "collisions_per_trial": round(sum(r["collisions"] for r in rs) / n, 3) if n else 0.0,
        "tracking_rmse_m": round(float(np.median(rmse)), 4) if rmse else None,
        "update_ms_median": round(float(np.median([r["update_ms_median"] for r in rs])), 4) if rs else None,
        "update_cpu_ms_median": round(float(np.median([r["update_cpu_ms_median"] for r in rs])), 4) if rs else None,
        "outcomes": {o: sum(r["outcome"] == o for r in rs) for o in sorted({r["outcome"] for r in rs})},
    }


def run(args) -> int:
    spec = validate(args)
    model = load_map(spec.map_path)
    print(f"qrnav experiment kidnap: map {model.name}, {spec.trials} trials, seed {spec.seed}, "
          f"estimator {spec.estimator}, put-down {spec.put_down} ({'announced' if spec.announced else 'silent'}), "
          f"camera {spec.camera}, {spec.workers} workers -> {spec.out}", flush=True)
    t0 = time.time()
    rows, first = [], None
    jobs = [(spec, i) for i in range(spec.first_trial, spec.first_trial + spec.trials)]
    out = Path(spec.out)
    # rows are written as trials finish: a run that is stopped keeps every finished trial's rows
    with ProcessPoolExecutor(max_workers=spec.workers) as pool, open(out / "trials.jsonl", "w") as raw:
        for done, result in enumerate(pool.map(_one, jobs, chunksize=1), 1):
            for d, extra in result:
                rows.append(d)
                raw.write(json.dumps(d) + "\n")
                if extra is not None and d["navigator"] == "ours" and first is None:
                    first = (d, extra)
            raw.flush()
            _progress(done, spec.trials, t0)
    print(file=sys.stderr)
    with open(out / "trials.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: json.dumps(v) if isinstance(v, list | dict) else v for k, v in r.items()})
    per_estimator = {name: summarise(rows, "ours", name) for name in spec.estimators}
    ours, base = per_estimator[spec.estimators[0]], summarise(rows, "baseline") if spec.baseline else None
    exact = [r["exact_relocalise_s"] for r in rows if r.get("exact_relocalise_s") is not None]
    gaps = [r["relocalise_s"] - r["exact_relocalise_s"] for r in rows
            if r.get("exact_relocalise_s") is not None and r["relocalise_s"] is not None]
    summary = {"map": model.name, "seed": spec.seed, "trials": spec.trials, "estimator": spec.estimator,
               "put_down": spec.put_down, "announced": spec.announced, "camera": spec.camera,
               "wall_time_s": round(time.time() - t0, 1),
               "success_rate": ours["success_rate"], "baseline_success_rate": base["success_rate"] if base else None,
               "wrong_transitions": ours["wrong_transitions"], "median_relocalise_s": ours["median_relocalise_s"],
               "exact_median_relocalise_s": round(float(np.median(exact)), 2) if exact else None,
               "relocalise_gap_vs_exact_median_s": round(float(np.median(gaps)), 2) if gaps else None,
               "ours": ours, "baseline": base, "estimators": per_estimator}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    _print_table(per_estimator, base)
    from .plots import plot_experiment  # matplotlib: a slow import only the pictures need

    pictures = plot_experiment(rows, first, model, out)
    print(f"  wrote {out / 'trials.csv'}, {out / 'trials.jsonl'}, {out / 'summary.json'}, "
          + ", ".join(str(p) for p in pictures))
    if args.json:
        print(json.dumps(summary))
    return 0


def _progress(done: int, total: int, t0: float) -> None:
    width = 30
    filled = int(width * done / total)
    rate = done / max(time.time() - t0, 1e-9)
    eta = (total - done) / rate if rate else 0
    print(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} trials, {rate:.2f}/s, eta {eta:.0f} s",
          end="", file=sys.stderr, flush=True)
    if os.environ.get("CI") and done % max(1, total // 10):
        return


def _print_table(per_estimator: dict[str, dict], base: dict | None) -> None:
    def ci(s):
        return f"{s['success_rate']:.3f} [{s['success_ci95'][0]:.3f}, {s['success_ci95'][1]:.3f}]"

    cols = [("success rate", ci),
            ("wrong transitions / trial", lambda s: f"{s['wrong_transitions_per_trial']:.3f}"),
            ("wrong per 1000 transitions", lambda s: f"{s['wrong_per_1000_transitions']:.2f}"),
            ("relocalised (trials)", lambda s: f"{s['relocalised']}"),
            ("median time to relocalise [s]", lambda s: f"{s['median_relocalise_s']}"),
            ("p95 time to relocalise [s]", lambda s: f"{s['p95_relocalise_s']}"),
            ("collisions / trial", lambda s: f"{s['collisions_per_trial']:.3f}"),
            ("tracking RMSE [m] (median)", lambda s: f"{s['tracking_rmse_m']}"),
            ("update CPU [ms] (median)", lambda s: f"{s['update_cpu_ms_median']}")]
    columns = [(f"qrnav_prob ({name})", s) for name, s in per_estimator.items()]
    if base:
        columns.append(("original (baseline)", base))
    print("\n  " + f"{'':32}" + "".join(f" {title:>28}" for title, _ in columns))
    for name, fmt in cols:
        print(f"  {name:32}" + "".join(f" {fmt(s):>28}" for _, s in columns))
    for title, s in columns:
        print(f"  outcomes, {title}: {s['outcomes']}")
