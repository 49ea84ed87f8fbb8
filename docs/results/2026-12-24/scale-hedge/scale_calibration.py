"""Calibration of the learnt wheel scale at the lift: z = (the world's scale, in the filter's terms, minus the
cloud's weighted mean) / its weighted spread, over many trials; each trial stops at its lift.

python scale_calibration.py DRIFT SEED TRIALS [FIRST]   (a JSON summary line, then one line per trial)
"""

import json
import math
import sys

import numpy as np

from sim.mission import _Trial, with_estimator
from sim.scenario import plan_trial
from sim.sweep import _flag_defaults, make_cell
from sim.trials import cell_map


class Lifted(Exception):
    """The trial has reached its lift: the figures are taken, the rest is not run."""


def at_lift(trial, index: int, out: list):
    est = trial.stack.estimator

    def record():
        w, scales, turns = est.weights, est.scales[:, 0], est.scales[:, 1]
        mu, tmu = float(w @ scales), float(w @ turns)
        sd, tsd = math.sqrt(float(w @ (scales - mu) ** 2)), math.sqrt(float(w @ (turns - tmu) ** 2))
        need, tneed = 1 / trial.world.odom.scale - 1, 1 / trial.world.odom.turn_scale - 1
        out.append({"trial": index, "need": need, "mu": mu, "sd": sd, "z": (need - mu) / sd, "tneed": tneed,
                    "tmu": tmu, "tsd": tsd, "tz": (tneed - tmu) / tsd, "dist": trial.world.distance_m,
                    "p": est.belief().probability, "t": trial.world.t})
        raise Lifted

    return record


def main() -> int:
    drift, seed, n = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    first = int(sys.argv[4]) if len(sys.argv) > 4 else 0
    cell = make_cell({"map": "diem", "no_baseline": True, "odometry_drift": drift}, _flag_defaults())
    model = cell_map(cell)
    out: list = []
    for i in range(first, first + n):
        plan = plan_trial(model, cell.scenario, seed, i)
        trial = _Trial(model, with_estimator(cell.scenario, "pf", "active"), plan, "ours", False, None, False, 0.1)
        trial.stack.estimator.kidnapped = at_lift(trial, i, out)
        try:
            trial.run()
        except Lifted:
            pass
    z, tz = np.array([r["z"] for r in out]), np.array([r["tz"] for r in out])
    print(json.dumps({"drift": drift, "seed": seed, "n": len(z), "z_sd": float(z.std()), "z_mean": float(z.mean()),
                      "frac_abs_z_gt2": float((abs(z) > 2).mean()), "tz_sd": float(tz.std()),
                      "median_learnt_sd": float(np.median([r["sd"] for r in out])),
                      "median_dist": float(np.median([r["dist"] for r in out]))}))
    for r in out:
        print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
