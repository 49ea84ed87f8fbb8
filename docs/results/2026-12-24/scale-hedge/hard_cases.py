"""Kidnap trials whose world odometry scale error is large, run under several filter settings on the same trials.

Wrong transitions are ~1-3 per 1000 at 10% drift, too rare to compare settings on a few hundred ordinary trials;
the ones seen so far came with a learnt wheel scale far from the world's. This picks the trials of a seed whose
world scale draw is beyond --z sigma (the world's own generator, before any trial runs) and runs each setting on
them, paired. Rows go to OUT/rows.jsonl as each finishes (a rerun skips those done).

python hard_cases.py --seed 4 --drift 0.10 --candidates 2000 --z 1.8 --cells '[{}, {"robot.x.y": 0.5}]' --out DIR
"""
import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from sim.scenario import plan_trial
from sim.sweep import _flag_defaults, make_cell
from sim.trials import cell_map, trial_rows


def cell_for(drift, overrides, profile):
    values = {"map": "diem", "no_baseline": True, "odometry_drift": drift, **overrides}
    if profile:
        values["camera_profile"] = profile
    return make_cell(values, _flag_defaults())


def world_z(cell, seed, index):
    plan = plan_trial(cell_map(cell), cell.scenario, seed, index)
    return float(np.random.default_rng([plan.seed, 1]).standard_normal())


def run_one(drift, name, overrides, profile, seed, index):
    row = trial_rows(cell_for(drift, overrides, profile), seed, index)[0]
    keep = ("trial", "outcome", "success", "relocalise_s", "wrong_transitions", "transitions", "sim_time_s")
    return {"cell": name, **{k: row.get(k) for k in keep}}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seed", type=int, default=4)
    p.add_argument("--drift", type=float, default=0.10)
    p.add_argument("--profile", default="")
    p.add_argument("--candidates", type=int, default=2000)
    p.add_argument("--z", type=float, default=1.8)
    p.add_argument("--cells", default="[{}]", help="a JSON list of override dicts, one per setting")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", required=True)
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    cells = {json.dumps(c, sort_keys=True): c for c in json.loads(a.cells)}
    base = cell_for(a.drift, {}, a.profile)
    picked = [i for i in range(a.candidates) if abs(world_z(base, a.seed, i)) >= a.z]
    print(f"seed {a.seed}, drift {a.drift}: {len(picked)} of {a.candidates} trials with |world scale z| >= {a.z}",
          flush=True)
    path = os.path.join(a.out, "rows.jsonl")
    done = set()
    if os.path.exists(path):
        done = {(r["cell"], r["trial"]) for r in map(json.loads, open(path))}
    jobs = [(c, i) for i in picked for c in cells if (c, i) not in done]
    with open(path, "a") as f, ProcessPoolExecutor(a.workers) as pool:
        futs = [pool.submit(run_one, a.drift, c, cells[c], a.profile, a.seed, i) for c, i in jobs]
        for k, fut in enumerate(as_completed(futs), 1):
            f.write(json.dumps(fut.result()) + "\n")
            f.flush()
            if k % 20 == 0:
                print(f"  {k}/{len(jobs)}", flush=True)
    rows = [json.loads(x) for x in open(path)]
    for c in cells:
        r = [x for x in rows if x["cell"] == c and x["trial"] in picked]
        wrong = sum(x["wrong_transitions"] or 0 for x in r)
        trans = sum(x["transitions"] or 0 for x in r)
        succ = sum(bool(x["success"]) for x in r)
        rel = sorted(x["relocalise_s"] for x in r if x["relocalise_s"] is not None)
        med = rel[len(rel) // 2] if rel else None
        print(f"{c}: {len(r)} trials, success {succ}, wrong {wrong} of {trans} transitions, "
              f"trials with a wrong {sum(1 for x in r if x['wrong_transitions'])}, relocalised median {med} s")


if __name__ == "__main__":
    sys.exit(main())
