"""`qrnav bench estimator`: filter speed beside a per-particle loop, the exact filter's cost, PF vs exact.

A full update is: odometry (0.1 m, applied) + one sighting update + resampling when ESS asks.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

from ..estimation import make_estimator
from ..estimation.records import Pose2D, Sighting
from ..headings import Heading
from ..mapmodel import load_map
from ..perception.payload import parse_payload

START_COV = np.diag([0.02, 0.02, 0.005])  # the tracked start: ~0.14 m and 4 degrees


def _tracking_setup(model, seed: int):
    """A robot driving into C (DIEM) with its sightings precomputed along the way."""
    from sim.scripted import ScriptedRobot

    from ..estimation.models import SightingModel

    sensor = SightingModel(model)
    node, heading = ("C", Heading.NORTH) if "C" in model.nodes else model.arrival_states()[0]
    x, y = model.approach_point(node, heading)
    yaw = model.heading_yaw(heading)
    start = (x - 2.5 * math.cos(yaw), y - 2.5 * math.sin(yaw), yaw)
    robot = ScriptedRobot(start, sensor, np.random.default_rng(seed), sight_every=1, speed=0.1, dt=1.0)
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


REFERENCE_CELL_M = 0.05  # the oracle's cells: at the default 0.1 m the grid itself is off by up to ~0.2 (see README)


def _time_resamplers(pf, seed: int) -> dict[str, float]:
    """Microseconds per call of each resampler on a tracked cloud's weights (after one more sighting)."""
    from ..estimation.resampling import filterpy_systematic, state_stratified_resample, systematic_resample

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


def _tv_sequences(seed: int) -> list[dict]:
    """PF and FG (and the default 0.1 m grid) against a 0.05 m grid filter, sighting by sighting, on both maps."""
    from sim.scripted import ScriptedRobot

    out = []
    for map_name in ("diem", "grid3"):
        model = load_map(map_name)
        for k, (node, heading) in enumerate(model.arrival_states()[2:8:2]):
            ests = {"pf": make_estimator("pf", model, np.random.default_rng(seed + k)),
                    "fg": make_estimator("fg", model, np.random.default_rng(seed + k)),
                    "grid_0.1": make_estimator("exact", model, np.random.default_rng(seed + k)),
                    "reference": make_estimator("exact", model, np.random.default_rng(seed + k),
                                                cell_m=REFERENCE_CELL_M)}
            x, y = model.approach_point(node, heading)
            robot = ScriptedRobot((x, y, model.heading_yaw(heading)), ests["pf"].sensor,
                                  np.random.default_rng(seed + 50 + k))
            tvs: dict[str, list[float]] = {name: [] for name in ests if name != "reference"}
            cx, cy = model.nodes[node].centre
            for events in (robot.look(1), robot.drive_to(cx, cy)):
                for ev in events:
                    for est in ests.values():
                        est.update(ev) if isinstance(ev, Sighting) else est.predict(ev)
                    if isinstance(ev, Sighting):
                        ref = ests["reference"].belief().distribution
                        for name, series in tvs.items():
                            series.append(0.5 * float(np.abs(ests[name].belief().distribution - ref).sum()))
            if tvs["pf"]:
                row = {"map": map_name, "start": f"{node}/{heading.name}", "sightings": len(tvs["pf"])}
                for name, series in tvs.items():
                    row.update({f"{name}_first": round(series[0], 3), f"{name}_max": round(max(series), 3),
                                f"{name}_final": round(series[-1], 3)})
                out.append(row)
    return out


def run(args) -> int:
    model = load_map(args.map)
    start, steps = _tracking_setup(model, args.seed)
    print(f"qrnav bench estimator: map {model.name}, seed {args.seed}, {len(steps)} steps per pass")
    results = {}
    for n in (500, 2000, 10000):
        pf = make_estimator("pf", model, np.random.default_rng(args.seed), n_particles=n)
        _time_full_updates(pf, start, steps[:3], 1)  # warm-up
        results[n] = _time_full_updates(pf, start, steps, max(1, 6000 // (n // 10 + len(steps))))
        print(f"  PF (default: stratified, regularised, refined), {n:>5} particles: {results[n]:7.0f} full updates/s")
    # the same filter as the loop below: motion, ambiguous likelihood, systematic resampling
    core = make_estimator("pf", model, np.random.default_rng(args.seed), n_particles=2000, resampler="systematic",
                          regularise=False, refine_factor=1, recovery_enabled=False)
    core_rate = _time_full_updates(core, start, steps, 10)
    print(f"  PF core (as the loop: systematic resampling only),  2000 particles: {core_rate:7.0f} full updates/s")

    # the per-particle loop baseline, same filter, the same drive once
    from ..estimation.models import SightingModel
    from .loop_pf import LoopParticleFilter

    sensor = SightingModel(model)
    rng = np.random.default_rng(args.seed)
    init = rng.multivariate_normal(start, START_COV, size=2000)
    loop = LoopParticleFilter(sensor, make_estimator("pf", model, rng).config.motion, init, rng)
    t0 = time.perf_counter()
    for odom, z in steps:
        rot1, trans, rot2 = odom.deltas()
        loop.predict(rot1, trans, rot2)
        parsed = parse_payload(z.payload)
        loop.update(z, sensor.matching(parsed.command, parsed.sign_id))
    loop_rate = len(steps) / (time.perf_counter() - t0)
    speedup = core_rate / loop_rate
    print(f"  per-particle Python loop of the core,               2000 particles: {loop_rate:7.1f} full updates/s"
          f"  (vectorised core {speedup:.0f}x faster)")

    resampling = _time_resamplers(core, args.seed)
    print("  resampling 2000 weights: " + ", ".join(f"{name} {us:.0f} us" for name, us in resampling.items())
          + f"  (filterpy / ours {resampling['filterpy systematic'] / resampling['systematic']:.1f}x)")

    ex = make_estimator("exact", model, np.random.default_rng(args.seed))
    ex.set_pose(Pose2D(*start), START_COV)
    t0 = time.perf_counter()
    for odom, z in steps[:5]:
        ex.predict(odom)
        ex._fused_here.clear()
        ex.update(z)
    exact_ms = (time.perf_counter() - t0) / min(5, len(steps)) * 1e3
    print(f"  exact grid filter ({ex.K} headings x {len(ex.free_flat)} cells): {exact_ms:.1f} ms per full update "
          f"({results[2000] * exact_ms / 1e3:.0f}x the PF at 2000)")

    print(f"  total variation of the (node, heading) distribution from a {REFERENCE_CELL_M} m grid filter "
          "(first / max / final over the sightings of scripted drives)")
    tv = _tv_sequences(args.seed)
    for row in tv:
        cells = "   ".join(f"{name} {row[name + '_first']:.3f}/{row[name + '_max']:.3f}/{row[name + '_final']:.3f}"
                           for name in ("pf", "fg", "grid_0.1"))
        print(f"    {row['map']:<5} from {row['start']:<9} {row['sightings']:3d} sightings: {cells}")
    summary = {
        "map": model.name, "seed": args.seed,
        "updates_per_s_500": round(results[500], 1), "updates_per_s_2000": round(results[2000], 1),
        "updates_per_s_10000": round(results[10000], 1), "core_updates_per_s_2000": round(core_rate, 1),
        "loop_updates_per_s_2000": round(loop_rate, 2),
        "speedup_vs_loop_2000": round(speedup, 1), "exact_ms_per_update": round(exact_ms, 2),
        "resample_us": {name: round(us, 1) for name, us in resampling.items()},
        "tv_reference_cell_m": REFERENCE_CELL_M,
        "tv_first_max": max(r["pf_first"] for r in tv),
        "tv_final_max": max(r["pf_final"] for r in tv),
        "tv_final_median": float(np.median([r["pf_final"] for r in tv])),
        "tv_max": max(r["pf_max"] for r in tv),
        "fg_tv_final_max": max(r["fg_final"] for r in tv),
        "grid_0.1_tv_final_max": max(r["grid_0.1_final"] for r in tv), "tv_sequences": tv,
    }
    if args.json:
        print(json.dumps(summary))
    return 0
