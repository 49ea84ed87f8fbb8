"""`qrnav bench perception`: decode rate vs distance and yaw per backend, latency, pose error.

All frames are rendered (seeded) by the project's renderer: a 0.20 m sign in
an open room, the camera at distance D and sign yaw Y, with a little jitter so
frames differ; clean and with realistic degradations (blur, noise, uneven
lighting, low contrast, JPEG). Every backend decodes the same frames.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..headings import Command
from ..mapfile import parse_map
from ..payload import parse_payload
from ..perception.camera import OAKD_RGB
from ..perception.decode import SignReader, raw_backends
from ..perception.geometry import geometry_from_corners
from ..perception.render import REALISTIC, CameraRenderer, Degradation, code_modules
from ..perception.sighting_model import fit_from_cells

DISTANCES = (0.3, 0.5, 0.7, 1.0, 1.3, 1.6, 1.8, 2.0, 2.2, 2.4, 2.6, 3.0, 3.5, 4.0)
YAWS_DEG = (0, 15, 30, 45, 60, 70)
QUICK_DISTANCES = (0.5, 1.0, 1.8, 2.2, 3.0)
QUICK_YAWS_DEG = (0, 15, 45)
SIGN_SIZE_M = 0.20
EXPOSURE_S = 0.03  # OAK-D auto exposure indoors: turns motion blur into an angular speed
TURNING = Degradation(blur_sigma_px=0.6, motion_blur_px=8.0, noise_sigma=4.0, lighting_gradient=0.3, contrast=0.8,
                      jpeg_quality=80)
NEAREST_FIT_M = 0.5  # closer than this a 0.20 m sheet overflows a 640x480 frame at 69 deg HFOV


def bench_world(payload: str):
    """One sign at the east wall of an open 12 x 10 m room, facing west.

    The sign's node A is a four-way junction (neighbours in every heading, inside the room), so that every
    command leads somewhere, as the map loader requires; only the room and the sign are ever rendered.
    """
    data = {
        "name": "BENCH", "frame": {"north": "+x", "east": "-y"},
        "arrival_sides": {"NORTH": "DOWN", "EAST": "SX", "SOUTH": "UP", "WEST": "DX"}, "node_radius_m": 2.0,
        "nodes": {"A": {"centre": [0.0, 0.0], "approach": {"DOWN": [-1.0, 0.0], "UP": [0.5, 0.0], "SX": [0.0, 1.0],
                                                             "DX": [0.0, -1.0]}},
                  "B": {"centre": [-5.0, 0.0], "approach": {"UP": [-4.0, 0.0]}},
                  "N": {"centre": [0.6, 4.4], "approach": {"DOWN": [0.3, 4.4]}},
                  "E": {"centre": [-1.0, -4.0], "approach": {"SX": [-1.0, -3.5]}},
                  "W": {"centre": [-1.0, 4.0], "approach": {"DX": [-1.0, 3.5]}}},
        "adjacency": [["B", "NORTH", "A"], ["A", "NORTH", "N"], ["A", "EAST", "E"], ["A", "WEST", "W"]],
        "corridors": [{"polygon": [[-10.0, -5.0], [1.0, -5.0], [1.0, 5.0], [-10.0, 5.0]]}],
        "signs": [{"node": "A", "side": "DOWN", "payload": payload, "pose": [0.9, 0.0, 180.0], "size_m": SIGN_SIZE_M}],
    }
    return parse_map(data, "bench-world")


def _frames(distances, yaws, per_cell, degradations, rng):
    payloads = [c.value for c in Command]
    worlds = {p: (bench_world(p), None) for p in payloads}
    renderers = {p: CameraRenderer(worlds[p][0], OAKD_RGB) for p in payloads}
    k = 0
    for deg_name, deg in degradations:
        for d in distances:
            for yaw_deg in yaws:
                for _ in range(per_cell):
                    payload = payloads[k % len(payloads)]
                    k += 1
                    psi = math.radians(yaw_deg) * (1 if rng.random() < 0.5 else -1)
                    dd = d * (1 + 0.02 * rng.standard_normal())
                    cam = np.array([0.9 + dd * math.cos(math.pi + psi), dd * math.sin(math.pi + psi)])
                    look = math.atan2(-cam[1], 0.9 - cam[0]) + math.radians(8.0) * (2 * rng.random() - 1)
                    pose = (cam[0], cam[1], look)
                    frame = renderers[payload].render(pose, rng, deg)
                    truth_r = math.hypot(0.9 - cam[0], cam[1])
                    truth_b = math.atan2(-cam[1], 0.9 - cam[0]) - look
                    yield deg_name, d, yaw_deg, payload, frame, truth_r, truth_b


def run(args) -> int:
    rng = np.random.default_rng(args.seed)
    distances, yaws = (QUICK_DISTANCES, QUICK_YAWS_DEG) if args.quick else (DISTANCES, YAWS_DEG)
    per_cell = args.frames
    degradations = [("clean", Degradation()), ("degraded", REALISTIC), ("turning", TURNING)]
    backends = [SignReader(), *raw_backends()]
    names = [b.name for b in backends]
    print(f"qrnav bench perception: seed {args.seed}, {per_cell} frames per cell, 640x480, "
          f"sign {SIGN_SIZE_M} m, backends {', '.join(names)}")
    stats: dict = {}
    latency = {n: [] for n in names}
    wrong = {n: 0 for n in names}
    range_err, bearing_err = [], []
    for deg_name, d, yaw_deg, payload, frame, tr, tb in _frames(distances, yaws, per_cell, degradations, rng):
        for b in backends:
            t0 = time.perf_counter()
            found = b.decode(frame) if b.name == "qrnav" else b.decode(frame[:, :, 0])
            latency[b.name].append((time.perf_counter() - t0) * 1e3)
            key = (b.name, deg_name, d, yaw_deg)
            ok = any(det.text == payload for det in found)
            stats[key] = stats.get(key, 0) + ok
            for det in found:
                parsed = parse_payload(det.text)
                if parsed is not None and det.text != payload:
                    wrong[b.name] += 1
            if b.name == "qrnav" and ok and deg_name == "clean":
                det = next(det for det in found if det.text == payload)
                g = geometry_from_corners(det.corners, OAKD_RGB, SIGN_SIZE_M)
                if g is not None:
                    range_err.append(abs(g.range_m - tr) / tr * 100)
                    bearing_err.append(abs(math.degrees((g.bearing_rad - tb + math.pi) % (2 * math.pi) - math.pi)))

    def rate(name, deg, d, y):
        return stats.get((name, deg, d, y), 0) / per_cell

    def max_range(name, deg="clean"):
        """Largest tested distance up to which every distance (from NEAREST_FIT_M) decodes >= 95% at yaw <= 15."""
        best = 0.0
        for d in distances:
            if d < NEAREST_FIT_M:
                continue
            if all(rate(name, deg, d, y) >= 0.95 for y in yaws if y <= 15):
                best = d
            else:
                break
        return best

    for deg in ("clean", "degraded", "turning"):
        print(f"\n  decode rate, {deg} frames (rows: distance m; columns: yaw deg {', '.join(map(str, yaws))})")
        for name in names:
            print(f"    {name:<13} max range at yaw<=15: {max_range(name, deg):.1f} m")
            for d in distances:
                cells = "  ".join(f"{rate(name, deg, d, y) * 100:5.0f}" for y in yaws)
                print(f"      {d:4.1f} m  {cells}")
    print("\n  latency per 640x480 frame (ms): median / p95")
    for name in names:
        print(f"    {name:<13} {np.median(latency[name]):6.2f} / {np.percentile(latency[name], 95):6.2f}"
              f"   wrong commands: {wrong[name]}")
    raw_best = max(names[1:], key=lambda n: max_range(n))
    ours, theirs = max_range("qrnav"), max_range(raw_best)
    print(f"\n  qrnav reader reaches {ours:.1f} m, best raw backend ({raw_best}) {theirs:.1f} m "
          f"(ratio {ours / theirs if theirs else float('inf'):.2f})")
    if range_err:
        print(f"  pose from corners (clean, decoded): range error p95 {np.percentile(range_err, 95):.2f}%, "
              f"bearing error p95 {np.percentile(bearing_err, 95):.3f} deg")
    summary = {
        "seed": args.seed, "frames_per_cell": per_cell, "max_range_m_640": ours,
        "best_backend": raw_best, "best_backend_max_range_m_640": theirs,
        "max_range_by_backend": {n: max_range(n) for n in names},
        "max_range_degraded_by_backend": {n: max_range(n, "degraded") for n in names},
        "max_range_turning_by_backend": {n: max_range(n, "turning") for n in names},
        "median_ms_640": round(float(np.median(latency["qrnav"])), 3),
        "p95_ms_640": round(float(np.percentile(latency["qrnav"], 95)), 3),
        "median_ms_by_backend": {n: round(float(np.median(latency[n])), 3) for n in names},
        "range_err_p95_pct": round(float(np.percentile(range_err, 95)), 3) if range_err else None,
        "bearing_err_p95_deg": round(float(np.percentile(bearing_err, 95)), 4) if bearing_err else None,
        "wrong_commands": wrong["qrnav"], "wrong_commands_by_backend": wrong,
    }
    if getattr(args, "fit", None):
        _write_fit(args.fit, stats, distances, yaws, per_cell, range_err, bearing_err)
        print(f"  wrote the analytic sighting model fit to {args.fit}")
    if args.json:
        print(json.dumps(summary))
    return 0


def _write_fit(path, stats, distances, yaws, per_cell, range_err, bearing_err) -> None:
    modules = code_modules("STRAIGHTON")
    cells = []
    speeds = {"clean": 0.0, "degraded": 0.0, "turning": TURNING.motion_blur_px / (OAKD_RGB.fx * EXPOSURE_S)}
    for deg in ("clean", "degraded", "turning"):
        for d in distances:
            for y in yaws:
                ppm = OAKD_RGB.fx * (SIGN_SIZE_M / modules) / d
                cells.append({"degradation": deg, "distance_m": d, "yaw_deg": y, "px_per_module": ppm,
                              "yaw_rad": math.radians(y), "speed_rad_s": speeds[deg],
                              "decoded": stats.get(("qrnav", deg, d, y), 0), "frames": per_cell})
    noise = {"range_fraction": float(np.percentile(range_err, 68.3)) / 100 if range_err else 0.01,
             "bearing_rad": math.radians(float(np.percentile(bearing_err, 68.3))) if bearing_err else 0.005,
             "sign_yaw_rad": math.radians(8.0)}
    used = [c for c in cells if c["degradation"] != "clean" and c["distance_m"] >= NEAREST_FIT_M]
    fit = fit_from_cells(used, OAKD_RGB.fx, noise)
    Path(path).write_text(json.dumps({"fit": fit, "fitted_on": "degraded and turning frames, distance >= "
                                      f"{NEAREST_FIT_M} m (see cells)", "cells": cells}, indent=1))
