"""Each decision taken at p >= the threshold that the scorer counts wrong, in the given trials (active policy,
analytic camera at PROFILE, seed SEED), with its kind, its probability and the truth:

    python wrong_sure_decisions.py grid3 tb4-preview 2 27,55,58

The trials are rerun: the rows' counts say how many, this says which decision and why.
"""

import dataclasses
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[4]))

from sim import scorer  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.trials import Cell, trial_rows  # noqa: E402


def main(map_name: str, profile: str, seed: int, trials: list[int]) -> None:
    judged = scorer.Scorer._decision_right

    def spy(self, d, pose):
        right = judged(self, d, pose)
        if not right and d.probability >= self.threshold:
            truth = scorer.true_state(self.model, pose)
            print(f"  wrong at p {d.probability:.3f}: t {d.t:.1f} s, {d.kind} {d.node}/{d.heading} (sign {d.sign}); "
                  f"truth {truth[0]}/{truth[1].name if truth else None}, pose ({pose[0]:.2f}, {pose[1]:.2f}, "
                  f"{math.degrees(pose[2]):.0f} deg)")
        return right

    scorer.Scorer._decision_right = spy
    base = load_scenario("kidnap")
    world = dataclasses.replace(base.world, camera_profile=profile)
    robot = dataclasses.replace(base.robot, camera=dataclasses.replace(base.robot.camera, profile=profile))
    cell = Cell(dataclasses.replace(base, map=map_name, world=world, robot=robot), baseline=False)
    for t in trials:
        print(f"trial {t}:", flush=True)
        row = trial_rows(cell, seed, t)[0]
        print(f"  {row['outcome']}; sure decisions right {row['sure_decisions_right']} of {row['sure_decisions']}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), [int(x) for x in sys.argv[4].split(",")])
