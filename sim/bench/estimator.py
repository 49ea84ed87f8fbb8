"""`qrnav bench estimator`: filter speed beside a per-particle loop, the exact filter's cost, PF vs exact.

A full update is: odometry (0.1 m, applied) + one sighting update + resampling when ESS asks.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import time

import numpy as np

from qrnav_prob.config import require
from qrnav_prob.estimation import make_estimator
from qrnav_prob.estimation.likelihood import SightingModel
from qrnav_prob.estimation.resampling import filterpy_systematic, state_stratified_resample, systematic_resample
from qrnav_prob.headings import Heading
from qrnav_prob.mapfile import load_map
from qrnav_prob.navigation.evidence import EvidencePolicy
from qrnav_prob.payload import parse_payload
from qrnav_prob.records import Pose2D, Sighting

from ..scripted import ScriptedRobot
from .loop_pf import LoopParticleFilter

START_COV = np.diag([0.02, 0.02, 0.005])  # the tracked start: ~0.14 m and 4 degrees


def _tracking_setup(model, seed: int):
    """A robot driving into C (DIEM) with its sightings precomputed along the way."""
    node, heading = ("C", Heading.NORTH) if "C" in model.nodes else model.arrival_states()[0]
    x, y = model.approach_point(node, heading)
    yaw = model.heading_yaw(heading)
    start = (x - 2.5 * math.cos(yaw), y - 2.5 * math.sin(yaw), yaw)
    robot = ScriptedRobot(start, model, np.random.default_rng(seed), sight_every=1, speed=0.1, dt=1.0)
    steps = []
    pending = None
    for ev in robot.drive_to(x, y):
        if isinstance(ev, Sighting):
            if pending is not None:
                steps.append((pending, ev))
        else:
            pending = ev
    return start, steps


def _time_full_updates(est, start, steps, repeat: int) -> float:
    """Full updates per second over ``repeat`` passes of the drive, each from the start pose.

    Each pass starts again from the start pose (not timed): running the
    odometry on from the end of a pass while the sightings start over would be
    a silent kidnap, and the filter would (rightly) inject recovery particles.
    """
    elapsed = 0.0
    n = 0
    for _ in range(repeat):
        est.set_pose(Pose2D(*start), START_COV)
        t0 = time.perf_counter()
        for odom, z in steps:
            est.predict(odom)
            est._fused_here.clear()  # every step is a full update in this benchmark
            est.update(z)
        elapsed += time.perf_counter() - t0
        n += len(steps)
    return n / elapsed


def _time_resamplers(pf, seed: int) -> dict[str, float]:
    """Microseconds per call of each resampler on a tracked cloud's weights (after one more sighting)."""
    rng = np.random.default_rng(seed)
    w = pf.weights * rng.uniform(0.1, 1.0, len(pf.weights))  # unnormalised, as after an update
    states = pf.map.state_index(pf.poses[:, 0], pf.poses[:, 1], pf.poses[:, 2])
    calls = {"systematic": lambda: systematic_resample(w, rng),
             "filterpy systematic": lambda: filterpy_systematic(w, rng),
             "state-stratified": lambda: state_stratified_resample(w, states, rng)}
    out = {}
    for name, call in calls.items():
        call()
        t0 = time.perf_counter()
        for _ in range(200):
            call()
        out[name] = (time.perf_counter() - t0) / 200 * 1e6
    return out


def _tv_series(ests: dict, events) -> dict[str, list[float]]:
    """Feed every estimator the events; at each sighting, each one's TV from ests["reference"]."""
    tvs: dict[str, list[float]] = {name: [] for name in ests if name != "reference"}
    for ev in events:
        for est in ests.values():
            est.update(ev) if isinstance(ev, Sighting) else est.predict(ev)
        if isinstance(ev, Sighting):
            ref = ests["reference"].belief().distribution
            for name, series in tvs.items():
                series.append(0.5 * float(np.abs(ests[name].belief().distribution - ref).sum()))
    return tvs


def _tv_sequences(seed: int, pf_seeds: int, cell_m: float) -> list[dict]:
    """PF (pf_seeds seeds), FG and the default 0.1 m grid against a finer grid filter, sighting by sighting.

    Three drives on each map, each from a global belief: a look at a sign, then
    into the node. One row per drive; the PF's figures per seed, since its
    error is mostly chance (which twin mode gains) and one seed says little.
    """
    out = []
    for map_name in ("diem", "grid3"):
        model = load_map(map_name)
        for k, (node, heading) in enumerate(model.arrival_states()[2:8:2]):
            x, y = model.approach_point(node, heading)
            robot = ScriptedRobot((x, y, model.heading_yaw(heading)), model,
                                  np.random.default_rng(seed + 50 + k))
            cx, cy = model.nodes[node].centre
            events = [*robot.look(1), *robot.drive_to(cx, cy)]
            ests = {"fg": make_estimator("fg", model, np.random.default_rng(seed + k)),
                    "grid_0.1": make_estimator("exact", model, np.random.default_rng(seed + k)),
                    "reference": make_estimator("exact", model, np.random.default_rng(seed + k), cell_m=cell_m)}
            ests.update({f"pf{j}": make_estimator("pf", model, np.random.default_rng(seed + k + 100 * j))
                         for j in range(pf_seeds)})
            tvs = _tv_series(ests, events)
            if not tvs["fg"]:
                continue
            row = {"map": map_name, "start": f"{node}/{heading.name}", "sightings": len(tvs["fg"])}
            for name in ("fg", "grid_0.1"):
                series = tvs[name]
                row.update({f"{name}_first": round(series[0], 3), f"{name}_max": round(max(series), 3),
                            f"{name}_final": round(series[-1], 3)})
            pf = [tvs[f"pf{j}"] for j in range(pf_seeds)]
            row.update({"pf_first": [round(t[0], 3) for t in pf], "pf_max": [round(max(t), 3) for t in pf],
                        "pf_final": [round(t[-1], 3) for t in pf]})
            out.append(row)
    return out


def _ambiguous_update_us(seed: int, repeats: int = 30) -> dict[str, float]:
    """Microseconds per full update of a 2000 particle PF holding eight twin modes, rival moments on / off,
    and of one of those modes alone (the single-mode filter the ambiguous one is compared with).

    DIEM from C/WEST (a TV drive): a look and the drive in, stopped once the
    put-down cloud has settled to 2000 particles; the rest of the drive's
    updates are timed on copies of that filter, the median of ``repeats``.
    """
    model = load_map("diem")
    robot = ScriptedRobot((*model.approach_point("C", Heading.WEST), model.heading_yaw(Heading.WEST)), model,
                          np.random.default_rng(seed + 52))
    events = [*robot.look(1), *robot.drive_to(*model.nodes["C"].centre)]
    pf = make_estimator("pf", model, np.random.default_rng(seed))
    sightings_seen = 0
    for i, ev in enumerate(events):
        pf.update(ev) if isinstance(ev, Sighting) else pf.predict(ev)
        sightings_seen += isinstance(ev, Sighting)
        if sightings_seen > 1 and pf.phase.name == "TRACKING" and pf.n == pf.pf.n_particles:
            rest = events[i + 1:]
            break
    # one of the twin modes alone (its particles resampled to n): the single-mode filter on the same events
    single = copy.deepcopy(pf)
    states = model.state_index(pf.poses[:, 0], pf.poses[:, 1], pf.poses[:, 2])
    ok = states >= 0
    sel = np.flatnonzero(states == int(np.argmax(np.bincount(states[ok], pf.weights[ok]))))
    keep = np.random.default_rng(seed).choice(sel, pf.n, p=pf.weights[sel] / pf.weights[sel].sum())
    single.set_particles(pf.poses[keep].copy(), np.ones(pf.n))
    out = {}
    for label, start, rival in (("rival moments", pf, True), ("without", pf, False), ("single mode", single, True)):
        times = []
        for _ in range(repeats):
            est = copy.deepcopy(start)
            est.rivals.cfg = dataclasses.replace(est.rivals.cfg, moments=rival)
            t0 = time.perf_counter()
            for ev in rest:
                est.update(ev) if isinstance(ev, Sighting) else est.predict(ev)
            times.append((time.perf_counter() - t0) / sum(isinstance(ev, Sighting) for ev in rest))
        out[label] = float(np.median(times)) * 1e6
    return out


def _policy_decision_ms(seed: int, repeats: int = 20) -> dict[str, float]:
    """Milliseconds per decision of the active evidence policy on a 2000 particle PF, median of ``repeats``:
    a global belief (after a put-down) and the eight twin modes of ``_ambiguous_update_us``'s drive."""
    model = load_map("diem")
    pf = make_estimator("pf", model, np.random.default_rng(seed))
    policy = EvidencePolicy(model, pf.unseen, pf.config.unseen.detect_probability)
    robot = ScriptedRobot((*model.approach_point("C", Heading.WEST), model.heading_yaw(Heading.WEST)), model,
                          np.random.default_rng(seed + 52))
    out = {}
    for label in ("global", "twins"):
        if label == "twins":
            run_events = [*robot.look(1), *robot.drive_to(*model.nodes["C"].centre)]
            for ev in run_events[: len(run_events) // 2]:
                pf.update(ev) if isinstance(ev, Sighting) else pf.predict(ev)
        poses, weights = pf.weighted_poses()
        rng = np.random.default_rng(seed)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            policy.choose(poses, weights, None, rng, [])
            times.append(time.perf_counter() - t0)
        out[label] = float(np.median(times)) * 1e3
    return out


def _tv_long_twin_drive(seed: int, pf_seeds: int, cell_m: float) -> dict:
    """PF (pf_seeds seeds) vs a grid filter along a long drive whose twin never goes away.

    GRID3 from a global belief: a look at A's sign, then up the west column to G,
    back to A and up again (~50 m, 132 sightings). The middle column sees the
    same signs the same way, so the exact belief stays split ~50/50 to the end:
    what the PF's twin masses do over many sightings, which the short drives
    above do not show.
    """
    model = load_map("grid3")
    robot = ScriptedRobot((0.0, 1.4, -math.pi / 2), model, np.random.default_rng(seed + 6))
    events = [*robot.look(1), *robot.drive_to(0.0, 18.0), *robot.drive_to(0.0, 2.0), *robot.drive_to(0.0, 18.0)]
    ests = {"reference": make_estimator("exact", model, np.random.default_rng(seed), cell_m=cell_m)}
    ests.update({f"pf{j}": make_estimator("pf", model, np.random.default_rng(seed + 7 + 100 * j))
                 for j in range(pf_seeds)})
    pf = list(_tv_series(ests, events).values())
    return {"map": "grid3", "start": "A/SOUTH, G, A, G", "sightings": len(pf[0]),
            "pf_first": [round(t[0], 3) for t in pf], "pf_max": [round(max(t), 3) for t in pf],
            "pf_final": [round(t[-1], 3) for t in pf]}


ROUNDS = 5  # timed rounds, interleaved between the filters compared; each rate is the best round
# Every round times ~0.15-0.4 s (the loop's one drive ~0.3 s): a best of short rounds would favour the fast side.


def _loop_rate(model, start, steps, seed: int) -> float:
    """Full updates per second of the per-particle Python loop (same filter as the core), the drive once."""
    sensor = SightingModel(model)
    rng = np.random.default_rng(seed)
    init = rng.multivariate_normal(start, START_COV, size=2000)
    loop = LoopParticleFilter(sensor, make_estimator("pf", model, rng).config.motion, init, rng)
    t0 = time.perf_counter()
    for odom, z in steps:
        rot1, trans, rot2 = odom.deltas()
        loop.predict(rot1, trans, rot2)
        parsed = parse_payload(z.payload)
        loop.update(z, sensor.matching(parsed.command, parsed.sign_id))
    return len(steps) / (time.perf_counter() - t0)


def run(args) -> int:
    require("bench estimator", "--tv-seeds", args.tv_seeds, args.tv_seeds >= 0, "must be >= 0")
    require("bench estimator", "--tv-cell", args.tv_cell, 0.02 <= args.tv_cell <= 0.1, "must be in [0.02, 0.1] m")
    model = load_map(args.map)
    start, steps = _tracking_setup(model, args.seed)
    print(f"qrnav bench estimator: map {model.name}, seed {args.seed}, {len(steps)} steps per pass, "
          f"best of {ROUNDS} interleaved rounds (a shared machine is noisy; the ratios are what to read)")
    summary = {"map": model.name, "seed": args.seed, **_speed(model, start, steps, args.seed)}
    summary.update(_side_costs(model, start, steps, args.seed, summary["updates_per_s_2000"]))
    if args.tv_seeds > 0:
        summary.update(_tv_report(args.seed, args.tv_seeds, args.tv_cell))
    if args.json:
        print(json.dumps(summary))
    return 0


def _core_filter(model, seed: int):
    """The same filter as the per-particle loop: motion, ambiguous likelihood, systematic resampling."""
    return make_estimator("pf", model, np.random.default_rng(seed), n_particles=2000, resampler="systematic",
                          regularise=False, refine_factor=1, recovery_enabled=False, **{"rivals.moments": False})


def _speed(model, start, steps, seed: int) -> dict:
    """Full updates per second: the default filter at three sizes, its core, and the per-particle loop."""
    results = {}
    filters = {n: make_estimator("pf", model, np.random.default_rng(seed), n_particles=n)
               for n in (500, 2000, 10000)}
    # the same filter as the loop below: motion, ambiguous likelihood, systematic resampling
    core = _core_filter(model, seed)
    for est in (*filters.values(), core):
        _time_full_updates(est, start, steps[:3], 1)  # warm-up
    rates: dict[str, list[float]] = {}
    for _ in range(ROUNDS):
        for n, est in filters.items():
            passes = max(1, 6000 // (n // 10 + len(steps)))  # ~0.2-0.4 s a round, as long as the loop's
            rates.setdefault(n, []).append(_time_full_updates(est, start, steps, passes))
        rates.setdefault("core", []).append(_time_full_updates(core, start, steps, 25))
        rates.setdefault("loop", []).append(_loop_rate(model, start, steps, seed))
    for n in filters:
        results[n] = max(rates[n])
        print(f"  PF (default: stratified, regularised, refined), {n:>5} particles: {results[n]:7.0f} full updates/s")
    core_rate, loop_rate = max(rates["core"]), max(rates["loop"])
    print(f"  PF core (as the loop: systematic resampling only),  2000 particles: {core_rate:7.0f} full updates/s")
    speedup = core_rate / loop_rate
    per_round = [round(c / lo, 1) for c, lo in zip(rates["core"], rates["loop"], strict=True)]
    print(f"  per-particle Python loop of the core,               2000 particles: {loop_rate:7.1f} full updates/s"
          f"  (vectorised core {speedup:.0f}x faster; per round "
          + " ".join(f"{r:.0f}x" for r in per_round) + ")")

    return {
        "updates_per_s_500": round(results[500], 1), "updates_per_s_2000": round(results[2000], 1),
        "updates_per_s_10000": round(results[10000], 1), "core_updates_per_s_2000": round(core_rate, 1),
        "loop_updates_per_s_2000": round(loop_rate, 2),
        "speedup_vs_loop_2000": round(speedup, 1),
        "speedup_vs_loop_2000_per_round": per_round,
    }


def _side_costs(model, start, steps, seed: int, rate_2000: float) -> dict:
    """Resampling, the ambiguous belief's rival moments, the policy's decision, the exact grid filter."""
    resampling = _time_resamplers(_core_filter(model, seed), seed)
    print("  resampling 2000 weights: " + ", ".join(f"{name} {us:.0f} us" for name, us in resampling.items())
          + f"  (filterpy / ours {resampling['filterpy systematic'] / resampling['systematic']:.1f}x)")

    ambiguous = _ambiguous_update_us(seed)
    print(f"  ambiguous belief (DIEM, 8 twin modes), 2000 particles: {ambiguous['rival moments']:.0f} us per full "
          f"update with rival moments, {ambiguous['without']:.0f} us without; one of its modes alone "
          f"{ambiguous['single mode']:.0f} us (ambiguous / single mode "
          f"{ambiguous['rival moments'] / ambiguous['single mode']:.2f}x)")

    decision = _policy_decision_ms(seed)
    update_ms = 1e3 / rate_2000
    print(f"  active policy, 2000 particles: {decision['global']:.1f} ms per decision on a global belief, "
          f"{decision['twins']:.1f} ms on eight twin modes (a full PF update: {update_ms:.2f} ms; "
          f"{max(decision.values()) / update_ms:.0f}x)")

    ex = make_estimator("exact", model, np.random.default_rng(seed))
    ex.set_pose(Pose2D(*start), START_COV)
    t0 = time.perf_counter()
    for odom, z in steps[:5]:
        ex.predict(odom)
        ex._fused_here.clear()
        ex.update(z)
    exact_ms = (time.perf_counter() - t0) / min(5, len(steps)) * 1e3
    print(f"  exact grid filter ({ex.K} headings x {len(ex.free_flat)} cells): {exact_ms:.1f} ms per full update "
          f"({rate_2000 * exact_ms / 1e3:.0f}x the PF at 2000)")

    return {
        "exact_ms_per_update": round(exact_ms, 2),
        "resample_us": {name: round(us, 1) for name, us in resampling.items()},
        "ambiguous_update_us": {name: round(us, 1) for name, us in ambiguous.items()},
        "policy_decision_ms_2000": round(max(decision.values()), 2),
        "policy_decision_ms": {name: round(ms, 2) for name, ms in decision.items()},
    }


def _tv_report(seed: int, tv_seeds: int, tv_cell: float) -> dict:
    """The PF's distance (total variation) from a fine grid filter over scripted drives."""
    print(f"  total variation of the (node, heading) distribution from a {tv_cell} m grid filter over the "
          f"sightings of scripted drives from a global belief (PF: {tv_seeds} seeds, median [max] of "
          "first / max / final)")
    tv = _tv_sequences(seed, tv_seeds, tv_cell)
    for row in tv:
        pf = "/".join(f"{np.median(row['pf_' + key]):.3f}" for key in ("first", "max", "final"))
        pf_worst = "/".join(f"{max(row['pf_' + key]):.3f}" for key in ("first", "max", "final"))
        others = "   ".join(f"{name} {row[name + '_first']:.3f}/{row[name + '_max']:.3f}/{row[name + '_final']:.3f}"
                           for name in ("fg", "grid_0.1"))
        print(f"    {row['map']:<5} from {row['start']:<9} {row['sightings']:3d} sightings: pf {pf} [{pf_worst}]"
              f"   {others}")
    pf_all = {key: [v for r in tv for v in r["pf_" + key]] for key in ("first", "max", "final")}
    if tv:
        print(f"  PF over all drives and seeds: first <= {max(pf_all['first']):.3f}; final median "
              f"{np.median(pf_all['final']):.3f}, 90th percentile {np.percentile(pf_all['final'], 90):.3f}, max "
              f"{max(pf_all['final']):.3f}; max along a drive median {np.median(pf_all['max']):.3f}, "
              f"max {max(pf_all['max']):.3f}; share of drives within 0.05 throughout "
              f"{np.mean(np.array(pf_all['max']) <= 0.05):.2f}")
    long_drive = _tv_long_twin_drive(seed, tv_seeds, tv_cell)
    if long_drive:
        print(f"  PF on a long twin drive (GRID3 {long_drive['start']}, {long_drive['sightings']} sightings, "
              f"exact belief ~50/50 to the end): max along the drive median {np.median(long_drive['pf_max']):.3f}, max "
              f"{max(long_drive['pf_max']):.3f}; final median {np.median(long_drive['pf_final']):.3f}, max "
              f"{max(long_drive['pf_final']):.3f}")
    return {
        "tv_reference_cell_m": tv_cell, "tv_pf_seeds": tv_seeds,
        "tv_first_max": max(pf_all["first"]),
        "tv_final_max": max(pf_all["final"]),
        "tv_final_median": round(float(np.median(pf_all["final"])), 3),
        "tv_final_p90": round(float(np.percentile(pf_all["final"], 90)), 3),
        "tv_max": max(pf_all["max"]),
        "tv_share_within_0.05_throughout": round(float(np.mean(np.array(pf_all["max"]) <= 0.05)), 3),
        "fg_tv_final_max": max(r["fg_final"] for r in tv),
        "grid_0.1_tv_final_max": max(r["grid_0.1_final"] for r in tv), "tv_sequences": tv,
        "tv_long_twin_drive": long_drive,
    }
