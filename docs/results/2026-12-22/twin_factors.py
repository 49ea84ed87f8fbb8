"""How each fused update moves the odds of one group of nodes against its twin group, in the PF and in the exact
filter fed the same inputs (the experiment's exact shadow), during one trial.

Usage, from the repository root:
  python docs/results/2026-12-22/twin_factors.py TRIAL T0 T1 NODES_A NODES_B [experiment kidnap flags]
e.g. python docs/results/2026-12-22/twin_factors.py 4 180 300 A,B I,L --map diem --seed 3 --camera-profile tb4-preview
prints, for every update, camera frame (negative information) or odometry step between T0 and T1 [s] that moves
the odds P(NODES_A) / P(NODES_B) by more than 3 %, the estimator, the odds before and after, and the sighting.
"""

import math
import sys

from qrnav_prob.cli import build_parser
from qrnav_prob.estimation import base
from sim import mission
from sim.experiment import cell_from_args
from sim.mission import with_estimator
from sim.scenario import plan_trial
from sim.trials import cell_map


def main(argv: list[str]) -> int:
    trial, t0, t1 = int(argv[0]), float(argv[1]), float(argv[2])
    nodes_a, nodes_b = set(argv[3].split(",")), set(argv[4].split(","))
    args = build_parser().parse_args(["experiment", "kidnap", *argv[5:]])
    cell = cell_from_args(args)
    model = cell_map(cell)
    in_a = [i for i, name in enumerate(model.state_names) if name.split("/")[0] in nodes_a]
    in_b = [i for i, name in enumerate(model.state_names) if name.split("/")[0] in nodes_b]
    clock = {}

    def odds(est) -> float:
        d = est.belief().distribution
        return d[in_a].sum() / max(d[in_b].sum(), 1e-300)

    def watched(method_name):
        method = getattr(base.Estimator, method_name)

        def wrapper(self, *a, **k):
            t = clock["world"].t if "world" in clock else -1.0
            if not t0 <= t <= t1:
                return method(self, *a, **k)
            before = odds(self)
            out = method(self, *a, **k)
            after = odds(self)
            if before > 0 and after > 0 and abs(math.log(after / before)) > 0.03:
                z = a[0] if method_name == "update" else None
                what = f"{z.payload} range {z.range_m:.2f} bearing {z.bearing_rad:+.3f}" if z is not None else ""
                print(f"{t:6.1f} s {self.name:5s} {method_name:12s} odds {before:9.3f} -> {after:9.3f} "
                      f"(x{after / before:.2f}) {what}")
            return out
        setattr(base.Estimator, method_name, wrapper)

    for name in ("update", "camera_frame", "predict"):
        watched(name)
    start = mission._Trial.__init__

    def init(self, *a, **k):
        start(self, *a, **k)
        clock["world"] = self.world
    mission._Trial.__init__ = init
    plan = plan_trial(model, cell.scenario, args.seed, trial)
    res = mission.run_trial(model, with_estimator(cell.scenario, "pf", cell.policies[0]), plan, "ours",
                            exact_shadow=True)
    print(f"trial {trial}: {res.outcome}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
