"""Paired comparison of two runs' kidnap trial rows (ours), as docs/results/2026-12-25.md "Evening" used it.

    python compare_rows.py BEFORE-trials.csv[.gz] AFTER-trials.csv[.gz]

Success, wrong transitions, the relocalisation median and p95 with bootstrap 95% intervals (seed 0), the
first sighting's median, and, over the trials both runs hold, how many came out the same and the mean
change of the relocalisation time with its normal 95% interval.
"""

import csv
import gzip
import json
import sys

import numpy as np


def ours(path: str) -> dict:
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return {(r["map"], r["trial"], r["seed"]): r for r in csv.DictReader(f) if r["navigator"] == "ours"}


def relocalise_s(rows: list) -> np.ndarray:
    return np.array([float(r["relocalise_s"]) if r["relocalise_s"] else np.inf for r in rows])


def p95(values, axis=None):
    return np.percentile(values, 95, axis=axis)


def bootstrap(x: np.ndarray, stat, rng, n: int = 4000) -> tuple[float, float, float]:
    x = x[np.isfinite(x)]
    draws = stat(x[rng.integers(0, len(x), (n, len(x)))], axis=1)
    return float(stat(x)), float(np.percentile(draws, 2.5)), float(np.percentile(draws, 97.5))


def summary(rows: list, rng) -> dict:
    kidnapped = [r for r in rows if r["kidnapped"] == "True"]
    times = relocalise_s(rows)
    return {"kidnapped": len(kidnapped), "success": sum(r["success"] == "True" for r in kidnapped),
            "transitions": sum(int(r["transitions"]) for r in rows),
            "wrong": sum(int(r["wrong_transitions"]) for r in rows),
            "median_relocalise_s": bootstrap(times, np.median, rng), "p95_relocalise_s": bootstrap(times, p95, rng),
            "first_sighting_median_s": float(np.median([float(r["first_sighting_s"]) for r in rows
                                                        if r["first_sighting_s"]]))}


def main() -> None:
    before, after = ours(sys.argv[1]), ours(sys.argv[2])
    common = sorted(set(before) & set(after))
    rng = np.random.default_rng(0)
    out = {"before": summary([before[k] for k in common], rng), "after": summary([after[k] for k in common], rng)}
    same = sum(all(before[k][c] == after[k][c] for c in ("relocalise_s", "outcome", "transitions")) for k in common)
    change = relocalise_s([after[k] for k in common]) - relocalise_s([before[k] for k in common])
    change = change[np.isfinite(change)]
    half = 1.96 * float(np.std(change)) / np.sqrt(len(change))
    out["paired"] = {"trials": len(common), "same_outcome_transitions_and_relocalise_time": same,
                     "relocalise_diff_median_s": float(np.median(change)),
                     "relocalise_diff_mean_s": float(np.mean(change)),
                     "relocalise_diff_mean_ci95": [float(np.mean(change)) - half, float(np.mean(change)) + half]}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
