"""`qrnav bench robot`: what qrnav_prob costs per second of robot operation, stage by stage, in one thread.

A 120 s mission on DIEM from the simulator: frames rendered at the camera
profile's processing rate and read by the real reader (the camera node's
pipeline), wheel odometry at 20 Hz, lidar scans at 5 Hz, one kidnap (lifted
at 50 s, put down 5 s later somewhere else); the robot stack the ROS
navigator node runs (estimator, navigator with its active policy, executor)
closes the loop. Only the robot's code is timed (process CPU time around
each call), not the simulator's rendering or physics.

The mission is recorded (frames as PNG, the rest as JSON lines) and replayed
through the robot's code in a process of its own (``robot_replay``), so that
its peak resident memory is the robot's. Beside it, in the same run: the
stream through the per-particle Python loop filter (``loop_pf``), and every
frame read again by a single raw backend (zxing, one pass): the baselines the
figures are ratios against.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from qrnav_prob.config import require
from qrnav_prob.mapfile import load_map
from qrnav_prob.navigation.executor import Executor
from qrnav_prob.navigation.navigator import Navigator
from qrnav_prob.perception.geometry import NoiseModel
from qrnav_prob.perception.pipeline import FrameReader
from qrnav_prob.perception.render import CameraRenderer, degradation_for
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.records import Pose2D
from qrnav_prob.robot.config import RobotConfig
from qrnav_prob.robot.stack import STAGES, RobotStack
from qrnav_prob.settings import override

from ..scenario import load_scenario
from ..world import SimWorld, placed_signs

ODOMETRY_HZ = 20.0
LIFT_AT_S, LIFTED_S = 50.0, 5.0
MAX_SECONDS = 3600.0


def run(args) -> int:
    require("bench robot", "--seconds", args.seconds, 10.0 <= args.seconds <= MAX_SECONDS,
            f"must be 10..{MAX_SECONDS:.0f}")
    require("bench robot", "--replays", args.replays, 1 <= args.replays <= 20, "must be 1..20")
    profile = load_camera_profile(args.profile)
    model = load_map(args.map)
    cfg = override(RobotConfig(), {"camera.profile": args.profile})
    rate = cfg.camera.process_hz or profile.process_hz
    print(f"qrnav bench robot: {args.seconds:.0f} s on {model.name}, camera {profile.name} ({profile.width}x"
          f"{profile.height}) read at {rate:g} Hz, odometry {ODOMETRY_HZ:g} Hz, scans 5 Hz, one kidnap at "
          f"{LIFT_AT_S:g} s; estimator {cfg.estimator.kind} ({cfg.estimator.pf.n_particles} particles), policy "
          f"{cfg.navigator.policy}; seed {args.seed}", flush=True)
    with tempfile.TemporaryDirectory(prefix="qrnav-bench-robot-") as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        meta = record_mission(model, profile, cfg, args.seconds, args.seed, folder)
        recorded_s = time.perf_counter() - t0
        print(f"  recorded {meta['robot_s']:.0f} s of mission ({meta['frames']} frames) in {recorded_s:.0f} s; "
              f"replaying it {args.replays} times through the robot's code, each in a process of its own (each "
              "figure: its best replay)", flush=True)
        runs = [_replay(folder) for _ in range(args.replays)]
    out = best_of(runs)
    summary = {"map": model.name, "profile": profile.name, "seed": args.seed, "robot_s": meta["robot_s"],
               "process_hz": rate, "replays": len(runs), **out,
               "reader_median_ms_per_replay": [r["reader_median_ms"] for r in runs],
               "reader_p95_ms_per_replay": [r["reader_p95_ms"] for r in runs]}
    _print(summary)
    if args.json:
        print(json.dumps(summary))
    return 0


def _replay(folder: Path) -> dict:
    done = subprocess.run([sys.executable, "-m", "sim.bench.robot_replay", str(folder)], capture_output=True,
                          text=True, cwd=Path(__file__).resolve().parents[2])
    if done.returncode != 0:
        raise RuntimeError(f"the replay failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def best_of(runs: list[dict]) -> dict:
    """Each figure at its best over replays of one stream: the least time (a shared machine only ever adds
    time, as the estimator bench's best of rounds), the most memory; counts must agree (the replay is
    deterministic). The loop baseline's ratio is taken again from the best figures."""
    def merge(key: str, values: list):
        if isinstance(values[0], dict):
            return {k: merge(k, [v[k] for v in values]) for k in values[0]}
        if key.startswith("frames"):
            if len(set(values)) > 1:
                raise RuntimeError(f"replays of one stream disagree on {key}: {values}")
            return values[0]
        if values[0] is None:
            return None
        return max(values) if key == "peak_rss_mb" else min(values)

    out = {k: merge(k, [r[k] for r in runs]) for k in runs[0]}
    est, loop_total = _estimator_costs(out)
    out["estimator_speedup_vs_loop"] = round(loop_total / est, 1) if est > 0 else None
    return out


def _estimator_costs(figures: dict) -> tuple[float, float]:
    """Core-seconds per robot-second of the estimator (predict + update) and of the loop baseline's."""
    loop = figures["baseline"]["loop_estimator"]
    return (figures["estimator_predict_core_s_per_robot_s"] + figures["estimator_update_core_s_per_robot_s"],
            loop["estimator_predict_core_s_per_robot_s"] + loop["estimator_update_core_s_per_robot_s"])


def record_mission(model, profile, cfg: RobotConfig, seconds: float, seed: int, folder: Path) -> dict:
    """The closed-loop mission (the real reader on rendered frames drives the stack), as a stream on disk:
    events.jsonl (odometry, scans, frames, kidnap status, ticks, in order) and the frames as PNG."""
    rng = np.random.default_rng(seed)
    scenario = load_scenario("kidnap")
    start = model.arrival_states()[seed % len(model.arrival_states())]
    start_pose = (*model.approach_point(*start), model.heading_yaw(start[1]))
    world_cfg = dataclasses.replace(scenario.world, dt_s=1.0 / ODOMETRY_HZ, camera_profile=profile.name)
    world = SimWorld(model, world_cfg, np.random.default_rng([seed, 1]), start_pose)
    stack = RobotStack(model, cfg.make_estimator(model, np.random.default_rng(cfg.estimator.seed)),
                       Navigator(model, cfg.navigator_config()), Executor(cfg.executor))
    renderer = CameraRenderer.for_profile(placed_signs(model, world_cfg, np.random.default_rng([seed, 5])), profile)
    # OpenCV's threads left as they are: the renderer uses them, and only the replay is measured
    reader = FrameReader(profile.hfov_deg, cfg.camera.sign_size_m, NoiseModel.for_profile(profile.name))
    period = 1.0 / (cfg.camera.process_hz or profile.process_hz)
    events = []

    def event(kind, **kw):
        events.append(json.dumps({"kind": kind, "t": round(world.t, 6), **kw}))

    event("odom", pose=[float(v) for v in world.odom.pose])
    stack.odometry(0.0, Pose2D(*world.odom.pose))
    stack.start(0.0)
    next_frame, lifted_at, frames = 0.0, None, 0
    while world.t < seconds:
        if lifted_at is None and world.t >= LIFT_AT_S:
            world.lift()
            lifted_at = world.t
            event("kidnap", lifted=True)
            stack.kidnap(world.t, True)
        elif lifted_at is not None and world.lifted and world.t >= lifted_at + LIFTED_S:
            xy = model.free.sample(1, rng)[0]
            world.put_down((xy[0], xy[1], rng.uniform(-math.pi, math.pi)))
            event("kidnap", lifted=False)
            stack.kidnap(world.t, False)
        event("tick")
        cmd = stack.tick(world.t)
        inc = world.step(cmd.v, cmd.w)
        if inc is not None:
            event("odom", pose=[float(v) for v in inc.current.as_array()])
            stack.odometry(world.t, inc.current)
        if world.scan_due():
            scan = world.scan()
            event("scan", angle_min=scan.angle_min, increment=scan.angle_increment, max_range=scan.max_range_m,
                  ranges=[None if not math.isfinite(r) else round(float(r), 4) for r in scan.ranges])
            stack.scan(scan)
        if not world.lifted and world.t + 1e-9 >= next_frame:
            next_frame = max(next_frame + period, world.t - period)  # the profile's rate, on average
            frame = renderer.render(world.pose, rng, degradation_for(profile, world.angular_speed),
                                    obstacles=world.discs())
            name = f"frame{frames:05d}.png"
            cv2.imwrite(str(folder / name), frame)
            frames += 1
            event("frame", file=name)
            reading = reader.read(frame, world.t)
            stack.frame(world.t, reading.sightings, reading.payloads)
    (folder / "events.jsonl").write_text("\n".join(events))
    meta = {"map": str(model.source), "profile": profile.name, "robot_s": round(world.t, 3), "frames": frames}
    (folder / "stream.json").write_text(json.dumps(meta))
    return meta


def _print(summary) -> None:
    seconds = summary["robot_s"]
    print(f"  {summary['frames']} frames read ({summary['frames_decoded']} with a code) over {seconds:.0f} s")
    print("  core-seconds per robot-second, by stage:")
    for stage in ("reader", *STAGES):
        print(f"    {stage:<20} {summary[f'{stage}_core_s_per_robot_s']:8.4f}")
    print(f"    {'whole pipeline':<20} {summary['core_s_per_robot_s']:8.4f}  (a Raspberry Pi 4 core is ~3-4x slower "
          f"than one here: {3.5 * summary['core_s_per_robot_s']:.2f} of a Pi core)")
    single = summary["baseline"]["single_backend_reader"]
    print(f"  reader per frame: median {summary['reader_median_ms']} ms, p95 {summary['reader_p95_ms']} ms "
          f"(per replay: median {summary['reader_median_ms_per_replay']}, p95 {summary['reader_p95_ms_per_replay']}; "
          f"{summary['frames_decoded']} frames with a code); single backend (zxing, one pass): median "
          f"{single['reader_median_ms']} ms, p95 {single['reader_p95_ms']} ms ({single['frames_decoded']} frames)")
    est, loop_total = _estimator_costs(summary)
    print(f"  estimator: {est:.4f} core-s per robot-s; the per-particle loop filter on the same stream "
          f"{loop_total:.4f} ({summary['estimator_speedup_vs_loop']}x)")
    print(f"  peak resident memory of the robot's process: {summary['peak_rss_mb']:.0f} MB")
