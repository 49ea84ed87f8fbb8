"""The robot half of `qrnav bench robot`: a recorded mission stream replayed through the robot's code alone.

Run in its own process (``python -m sim.bench.robot_replay DIR``), so that its
peak resident memory is the robot's (no simulator, no renderer): the reader
on every frame (PNG, lossless), the wheel odometry, the scans and the kidnap
status through ``RobotStack``, one thread, CPU time per stage. Then, in the
same process, the baselines on the same stream: the per-particle loop filter
and a single raw backend. Prints one JSON object.
"""

from __future__ import annotations

import json
import math
import resource
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from qrnav_prob.mapfile import load_map
from qrnav_prob.navigation.executor import Executor
from qrnav_prob.navigation.navigator import Navigator
from qrnav_prob.payload import parse_payload
from qrnav_prob.perception.decode import ZxingBackend, to_grey
from qrnav_prob.perception.geometry import NoiseModel
from qrnav_prob.perception.pipeline import FrameReader
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.records import Pose2D, Scan
from qrnav_prob.robot.config import RobotConfig
from qrnav_prob.robot.stack import STAGES, RobotStack
from qrnav_prob.settings import override

from .loop_pf import LoopParticleFilter


def replay(folder: Path) -> dict:
    meta = json.loads((folder / "stream.json").read_text())
    events = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]
    model = load_map(meta["map"])
    profile = load_camera_profile(meta["profile"])
    cfg = override(RobotConfig(), {"camera.profile": meta["profile"]})
    est = cfg.make_estimator(model, np.random.default_rng(cfg.estimator.seed))
    stack = RobotStack(model, est, Navigator(model, cfg.navigator_config()), Executor(cfg.executor))
    reader = FrameReader(profile.hfov_deg, cfg.camera.sign_size_m, NoiseModel.for_profile(profile.name),
                         opencv_threads=cfg.camera.reader_threads)
    files = [folder / e["file"] for e in events if e["kind"] == "frame"]
    calls = _record_calls(est)
    reader_cpu, reader_ms, decoded = 0.0, [], 0
    started = False
    for e in events:
        t = e["t"]
        if not started:
            stack.start(t)
            started = True
        if e["kind"] == "odom":
            stack.odometry(t, Pose2D(*e["pose"]))
        elif e["kind"] == "scan":
            stack.scan(Scan(e["angle_min"], e["increment"], np.asarray(e["ranges"], float), e["max_range"], t))
        elif e["kind"] == "kidnap":
            stack.kidnap(t, e["lifted"])
        elif e["kind"] == "frame":
            frame = cv2.imread(str(folder / e["file"]), cv2.IMREAD_COLOR)  # (decoding the PNG is not timed)
            c0, t0 = time.process_time(), time.perf_counter()
            reading = reader.read(frame, t)
            reader_cpu += time.process_time() - c0
            reader_ms.append((time.perf_counter() - t0) * 1e3)
            decoded += bool(reading.payloads)
            stack.frame(t, reading.sightings, reading.payloads)
        elif e["kind"] == "tick":
            stack.tick(t)
    peak_mb = peak_resident_mb()
    seconds = meta["robot_s"]
    stage_cpu = {"reader": reader_cpu, **{s: stack.cpu_s[s] for s in STAGES}}
    out = {"frames": len(files), "frames_decoded": decoded, "peak_rss_mb": round(peak_mb, 1),
           "core_s_per_robot_s": round(sum(stage_cpu.values()) / seconds, 5),
           **{f"{s}_core_s_per_robot_s": round(v / seconds, 5) for s, v in stage_cpu.items()},
           "reader_median_ms": round(float(np.median(reader_ms)), 3) if reader_ms else None,
           "reader_p95_ms": round(float(np.percentile(reader_ms, 95)), 3) if reader_ms else None}
    out["baseline"] = {"loop_estimator": _loop_filter(model, est, calls, seconds),
                       "single_backend_reader": _single_backend(files, seconds)}
    est_cpu = stage_cpu["estimator_predict"] + stage_cpu["estimator_update"]
    loop = out["baseline"]["loop_estimator"]
    loop_total = (loop["estimator_predict_core_s_per_robot_s"] + loop["estimator_update_core_s_per_robot_s"]) * seconds
    out["estimator_speedup_vs_loop"] = round(loop_total / est_cpu, 1) if est_cpu > 0 else None
    return out


def peak_resident_mb() -> float:
    """This process's peak resident memory since its exec: VmHWM (Linux). Not ru_maxrss, which keeps the peak of
    the process image exec replaced: a child forked from the 300 MB bench process reported the bench's size."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _record_calls(est) -> list:
    """The estimator's motion steps and fused sightings, in order, as it runs (the loop filter replays them)."""
    calls: list = []
    apply_motion, update = est._apply_motion, est.update

    def spy_motion(rot1, trans, rot2):
        calls.append(("motion", (rot1, trans, rot2)))
        return apply_motion(rot1, trans, rot2)

    def spy_update(z):
        outcome = update(z)
        if outcome.value == "used":
            calls.append(("sighting", z))
        return outcome

    est._apply_motion, est.update = spy_motion, spy_update
    return calls


def _loop_filter(model, est, calls, seconds: float) -> dict:
    """The stream's motion steps and fused sightings through the per-particle loop filter: its CPU per stage."""
    rng = np.random.default_rng(0)
    n = getattr(getattr(est, "pf", None), "n_particles", 2000)
    start = np.column_stack([model.free.sample(n, rng), rng.uniform(-math.pi, math.pi, n)])
    loop = LoopParticleFilter(est.sensor, est.config.motion, start, rng)
    cpu = {"estimator_predict": 0.0, "estimator_update": 0.0}
    for kind, item in calls:
        c0 = time.process_time()
        if kind == "motion":
            loop.predict(*item)
            cpu["estimator_predict"] += time.process_time() - c0
        else:
            parsed = parse_payload(item.payload)
            loop.update(item, est.sensor.matching(parsed.command, parsed.sign_id))
            cpu["estimator_update"] += time.process_time() - c0
    return {f"{k}_core_s_per_robot_s": round(v / seconds, 5) for k, v in cpu.items()}


def _single_backend(files, seconds: float) -> dict:
    """Every frame read again by zxing alone, one pass (the reader's cheapest mode)."""
    single = ZxingBackend()
    cpu, ms, decoded = 0.0, [], 0
    for path in files:
        frame = cv2.imread(str(path), cv2.IMREAD_COLOR)
        c0, t0 = time.process_time(), time.perf_counter()
        found = single.decode(to_grey(frame))
        cpu += time.process_time() - c0
        ms.append((time.perf_counter() - t0) * 1e3)
        decoded += bool(found)
    return {"reader_core_s_per_robot_s": round(cpu / seconds, 5),
            "reader_median_ms": round(float(np.median(ms)), 3) if ms else None,
            "reader_p95_ms": round(float(np.percentile(ms, 95)), 3) if ms else None, "frames_decoded": decoded}


if __name__ == "__main__":
    print(json.dumps(replay(Path(sys.argv[1]))))
