"""How often the simulated camera reads a sign that the estimators' confident view says it should read.

    python tools/unseen_detection.py --trials 40 --seed 5 --map diem --camera-profile tb4-720p

Negative information weighs a hypothesis by 1 - detect_probability for each sign its confident view holds and
the window of frames did not read. This runs kidnap trials of ours and, at every window the estimator closes,
asks the same question at the TRUE pose: how many signs the confident view holds there (tested or not), and how
many of those the window did not read. 1 - missed / should is the window detection rate of the simulated
world (its camera comes from the reader's fitted detection model, with obstacles in the way), to hold the
estimators' ``estimator.common.unseen.detect_probability`` against. It wraps two simulator methods for the run;
nothing is changed on disk.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from qrnav_prob.estimation import unseen  # noqa: E402
from sim import mission  # noqa: E402
from sim.cli import add_cell_flags  # noqa: E402
from sim.experiment import cell_from_args  # noqa: E402
from sim.scenario import plan_trial  # noqa: E402
from sim.trials import cell_map  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=40)
    p.add_argument("--seed", type=int, default=5)
    add_cell_flags(p)
    args = p.parse_args(argv)
    cell = cell_from_args(args)
    model = cell_map(cell)
    closed: dict = {}
    counts = {"windows": 0, "should": 0, "missed": 0}
    window_of_frame = unseen.ViewWindows.frame
    trial_frame = mission._Trial._frame

    def frame(views, payloads, turn_rate):
        window = window_of_frame(views, payloads, turn_rate)
        closed["window"] = (window, views.model) if window is not None else None
        return window

    def trial_step(trial):
        closed["window"] = None
        trial_frame(trial)
        got = closed["window"]
        if got is None or trial.world.lifted:
            return
        window, view_model = got
        truth = np.asarray(trial.world.pose, float)[None, :]
        every_sign = unseen.UnseenWindow(np.ones(view_model.n_signs, bool), window.reach_m)
        counts["windows"] += 1
        counts["should"] += int(view_model.counts(truth, every_sign)[0])
        counts["missed"] += int(view_model.counts(truth, window)[0])

    unseen.ViewWindows.frame, mission._Trial._frame = frame, trial_step
    try:
        for i in range(args.trials):
            plan = plan_trial(model, cell.scenario, args.seed, i)
            mission.run_trial(model, mission.with_estimator(cell.scenario, "pf", "active"), plan, "ours")
    finally:
        unseen.ViewWindows.frame, mission._Trial._frame = window_of_frame, trial_frame
    should, missed = counts["should"], counts["missed"]
    rate = 1 - missed / should if should else math.nan
    # one-sided 95% lower bound (Clopper-Pearson for no misses: the rule of three; else a Wilson interval)
    z = 1.645
    lower = (rate + z * z / (2 * should) - z * math.sqrt(rate * (1 - rate) / should + z * z / (4 * should ** 2))) \
        / (1 + z * z / should) if should else math.nan
    assumed = cell.scenario.robot.estimator_config().unseen.detect_probability
    print(f"{model.name} {cell.scenario.world.camera_profile}, {args.trials} trials seed {args.seed}: "
          f"{counts['windows']} windows, {should} signs in the confident view at the true pose, {missed} not read: "
          f"detection {rate:.3f} (95% lower bound {lower:.3f}); the estimators assume {assumed}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
