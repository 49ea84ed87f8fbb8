"""Calibration of the learnt wheel scale at the lift: z = (the world's scale, in the filter's terms - learnt mean) /
learnt spread, over many trials. Stops each trial at its lift."""
import sys, math, json, numpy as np
from sim.sweep import _flag_defaults, make_cell
from sim.mission import _Trial, with_estimator
from sim.scenario import plan_trial
from sim.trials import cell_map
drift, seed, n = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
first = int(sys.argv[4]) if len(sys.argv) > 4 else 0
cell = make_cell({"map": "diem", "no_baseline": True, "odometry_drift": drift}, _flag_defaults())
model = cell_map(cell)
class Lifted(Exception): pass
out = []
for i in range(first, first + n):
    plan = plan_trial(model, cell.scenario, seed, i)
    tr = _Trial(model, with_estimator(cell.scenario, "pf", "active"), plan, "ours", False, None, False, 0.1)
    est = tr.stack.estimator
    def k():
        w = est.weights; sc = est.scales[:, 0]; mu = float(w @ sc); sd = math.sqrt(float(w @ (sc - mu) ** 2))
        need = 1 / tr.world.odom.scale - 1
        tsc = est.scales[:, 1]; tmu = float(w @ tsc); tsd = math.sqrt(float(w @ (tsc - tmu) ** 2))
        tneed = 1 / tr.world.odom.turn_scale - 1
        b = est.belief()
        out.append(dict(trial=i, need=need, mu=mu, sd=sd, z=(need - mu) / sd, tneed=tneed, tmu=tmu, tsd=tsd,
                        tz=(tneed - tmu) / tsd, dist=tr.world.distance_m, p=b.probability, t=tr.world.t))
        raise Lifted
    est.kidnapped = k
    try:
        tr.run()
    except Lifted:
        pass
z = np.array([r["z"] for r in out]); tz = np.array([r["tz"] for r in out])
print(json.dumps({"drift": drift, "seed": seed, "n": len(z), "z_sd": float(z.std()), "z_mean": float(z.mean()),
                  "frac_abs_z_gt2": float((abs(z) > 2).mean()), "tz_sd": float(tz.std()),
                  "median_learnt_sd": float(np.median([r["sd"] for r in out])),
                  "median_dist": float(np.median([r["dist"] for r in out]))}))
for r in out: print(json.dumps({k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()}))
