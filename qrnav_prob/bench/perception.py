"""`qrnav bench perception`: decode rate vs distance and yaw per backend, latency, pose error, on a camera profile.

All frames are rendered (seeded) by the project's renderer at the profile's
resolution, field of view and mount height: a 0.20 m sign in an open room,
the camera at distance D and sign yaw Y, with a little jitter so frames
differ; clean, with the profile's degradations (blur, noise, uneven light,
low contrast, JPEG), and turning (the motion blur of a turn over the
profile's exposure, at 0.3 and at 1 rad/s). Every backend decodes the same frames. ``--fit FILE``
fits the profile's detection model (``profiles.detection``) to the reader's
degraded and turning cells and writes it with its provenance.
"""

from __future__ import annotations

import datetime
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from .. import __version__
from ..angles import wrap
from ..config import require
from ..headings import Command
from ..mapfile import parse_map
from ..perception.decode import SignReader, raw_backends
from ..perception.geometry import geometry_from_corners
from ..perception.render import SIGN_CENTRE_HEIGHT_M, CameraRenderer, Degradation, code_modules, degradation_for
from ..profiles.camera import load_camera_profile
from ..profiles.detection import FEATURES, fit_detection

DISTANCES = (0.3, 0.5, 0.7, 1.0, 1.3, 1.6, 2.0, 2.4, 3.0, 3.5, 4.0, 4.5, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)
YAWS_DEG = (0, 15, 30, 45, 60, 70)
QUICK_DISTANCES = (0.5, 1.0, 1.8, 2.2, 3.0)
QUICK_YAWS_DEG = (0, 15, 45)
SIGN_SIZE_M = 0.20
TURN_RATES_RAD_S = {"turning-slow": 0.3, "turning": 1.0}  # turning frames: blurred over the profile's exposure
MAX_RANGE_RATE = 0.95  # a backend "reaches" a distance where it decodes this share at yaw <= 15 deg
MAX_FRAMES = 1000
CONDITIONS = ("clean", "degraded", *TURN_RATES_RAD_S)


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


def _frames(profile, distances, yaws, per_cell, rng):
    """(condition, distance, yaw, payload, frame, true range, true bearing, true relative sign yaw, speed)."""
    payloads = [c.value for c in Command]
    renderers = {p: CameraRenderer.for_profile(bench_world(p), profile) for p in payloads}
    conditions = [("clean", Degradation(), 0.0), ("degraded", degradation_for(profile), 0.0)]
    conditions += [(name, degradation_for(profile, w), w) for name, w in TURN_RATES_RAD_S.items()]
    k = 0
    for name, deg, speed in conditions:
        for d in distances:
            for yaw_deg in yaws:
                for _ in range(per_cell):
                    payload = payloads[k % len(payloads)]
                    k += 1
                    psi = math.radians(yaw_deg) * (1 if rng.random() < 0.5 else -1)
                    dd = d * (1 + 0.02 * rng.standard_normal())
                    cam = np.array([0.9 + dd * math.cos(math.pi + psi), dd * math.sin(math.pi + psi)])
                    look = math.atan2(-cam[1], 0.9 - cam[0]) + math.radians(8.0) * (2 * rng.random() - 1)
                    frame = renderers[payload].render((cam[0], cam[1], look), rng, deg)
                    truth_r = math.hypot(0.9 - cam[0], cam[1])
                    truth_b = math.atan2(-cam[1], 0.9 - cam[0]) - look
                    truth_yaw = wrap(math.pi - look - math.pi)  # the sign faces west (yaw pi)
                    yield name, d, yaw_deg, payload, frame, truth_r, truth_b, truth_yaw, speed


def run(args) -> int:
    require("bench perception", "--frames", args.frames, 1 <= args.frames <= MAX_FRAMES, f"must be 1..{MAX_FRAMES}")
    require("bench perception", "--seed", args.seed, args.seed >= 0, "must be >= 0")
    profile = load_camera_profile(args.profile)
    if args.fit:  # refuse an unwritable fit path now, not after the whole bench
        try:
            Path(args.fit).parent.mkdir(parents=True, exist_ok=True)
            Path(args.fit).touch()
        except OSError as exc:
            require("bench perception", "--fit", args.fit, False, f"cannot write: {exc.strerror}")
    rng = np.random.default_rng(args.seed)
    distances, yaws = (QUICK_DISTANCES, QUICK_YAWS_DEG) if args.quick else (DISTANCES, YAWS_DEG)
    backends = [SignReader(), *raw_backends()] if not args.reader_only else [SignReader()]
    print(f"qrnav bench perception: profile {profile.name} ({profile.width}x{profile.height}, {profile.hfov_deg} deg,"
          f" camera {profile.mount_height_m} m up), seed {args.seed}, {args.frames} frames per cell, sign "
          f"{SIGN_SIZE_M} m, backends {', '.join(b.name for b in backends)}", flush=True)
    tally = _Tally(backends, distances, yaws, args.frames, _nearest_fit_m(profile))
    for cond, d, yaw_deg, payload, frame, tr, tb, tyaw, _ in _frames(profile, distances, yaws, args.frames, rng):
        tally.decode(backends, cond, d, yaw_deg, payload, frame, profile.intrinsics, (tr, tb, tyaw))
    summary = tally.report(profile, args.seed)
    if args.fit:
        fit = _write_fit(args.fit, profile, tally.stats, distances, yaws, args.frames, tally.errors, args)
        summary["fit"] = fit
        print(f"  wrote the detection model of {profile.name} to {args.fit}: " +
              ", ".join(f"{k} {v:.4g}" for k, v in fit.items()))
    if args.json:
        print(json.dumps(summary))
    return 0


class _Tally:
    """Decodes per (backend, condition, distance, yaw), latencies, wrong payloads and pose errors."""

    def __init__(self, backends, distances, yaws, per_cell: int, nearest: float):
        self.names = [b.name for b in backends]
        self.distances, self.yaws, self.per_cell, self.nearest = distances, yaws, per_cell, nearest
        self.stats: dict = {}
        self.latency = {n: [] for n in self.names}
        self.wrong = dict.fromkeys(self.names, 0)
        self.errors = {"range": [], "bearing": [], "yaw": [], "ambiguous": [], "wrong_flip": [], "corner_px": []}

    def decode(self, backends, cond, d, yaw_deg, payload, frame, k, truth) -> None:
        for b in backends:
            t0 = time.perf_counter()
            found = b.decode(frame) if b.name == "qrnav" else b.decode(frame[:, :, 0])
            self.latency[b.name].append((time.perf_counter() - t0) * 1e3)
            key = (b.name, cond, d, yaw_deg)
            ok = any(det.text == payload for det in found)
            self.stats[key] = self.stats.get(key, 0) + ok
            self.wrong[b.name] += sum(det.text != payload for det in found)
            if b.name == "qrnav" and ok and cond != "turning":
                _measure(self.errors, next(det for det in found if det.text == payload), k, *truth)

    def rate(self, name, cond, d, y) -> float:
        return self.stats.get((name, cond, d, y), 0) / self.per_cell

    def max_range(self, name, cond="clean") -> float:
        """Largest distance up to which every tested distance (from where the code fits the frame) decodes
        MAX_RANGE_RATE at yaw <= 15 deg."""
        best = 0.0
        for d in self.distances:
            if d < self.nearest:
                continue
            if all(self.rate(name, cond, d, y) >= MAX_RANGE_RATE for y in self.yaws if y <= 15):
                best = d
            else:
                break
        return best

    def report(self, profile, seed: int) -> dict:
        """Prints the tables; returns the JSON summary."""
        names, yaws, errors, latency = self.names, self.yaws, self.errors, self.latency
        for cond in CONDITIONS:
            print(f"\n  decode rate, {cond} frames (rows: distance m; columns: yaw deg {', '.join(map(str, yaws))})")
            for name in names:
                print(f"    {name:<13} max range at yaw<=15: {self.max_range(name, cond):.1f} m")
                for d in self.distances:
                    print(f"      {d:4.1f} m  " + "  ".join(f"{self.rate(name, cond, d, y) * 100:5.0f}" for y in yaws))
        print(f"\n  latency per {profile.width}x{profile.height} frame (ms): median / p95")
        for name in names:
            print(f"    {name:<13} {np.median(latency[name]):6.2f} / {np.percentile(latency[name], 95):6.2f}"
                  f"   wrong payloads: {self.wrong[name]}")
        raw_best = max(names[1:] or names, key=self.max_range)
        ours, theirs = self.max_range("qrnav"), self.max_range(raw_best)
        print(f"\n  qrnav reader reaches {ours:.1f} m, best raw backend ({raw_best}) {theirs:.1f} m "
              f"(ratio {ours / theirs if theirs else float('inf'):.2f}); the code fits the frame from "
              f"{self.nearest:.2f} m")
        if errors["range"]:
            print(f"  pose from corners (decoded): range error p95 {np.percentile(errors['range'], 95) * 100:.2f}%, "
                  f"bearing error p95 {math.degrees(np.percentile(errors['bearing'], 95)):.3f} deg, sign yaw error "
                  f"68% {math.degrees(np.percentile(errors['yaw'], 68.3)):.1f} deg, ambiguous "
                  f"{np.mean(errors['ambiguous']):.2f}")
        median = round(float(np.median(latency["qrnav"])), 3)
        p95 = round(float(np.percentile(latency["qrnav"], 95)), 3)
        return {
            "profile": profile.name, "width": profile.width, "height": profile.height, "hfov_deg": profile.hfov_deg,
            "seed": seed, "frames_per_cell": self.per_cell, "nearest_fit_m": round(self.nearest, 3),
            "max_range_m": ours, "max_range_m_640": ours,
            "best_backend": raw_best, "best_backend_max_range_m_640": theirs,
            "max_range_by_backend": {n: self.max_range(n) for n in names},
            **{f"max_range_{c.replace('-', '_')}_by_backend": {n: self.max_range(n, c) for n in names}
               for c in ("degraded", "turning", "turning-slow")},
            "median_ms": median, "p95_ms": p95, "median_ms_640": median, "p95_ms_640": p95,
            "median_ms_by_backend": {n: round(float(np.median(latency[n])), 3) for n in names},
            "range_err_p95_pct": round(float(np.percentile(errors["range"], 95)) * 100, 3) if errors["range"] else None,
            "bearing_err_p95_deg": round(math.degrees(float(np.percentile(errors["bearing"], 95))), 4)
            if errors["bearing"] else None,
            "wrong_commands": self.wrong["qrnav"], "wrong_commands_by_backend": self.wrong,
        }


def _measure(errors: dict, det, k, tr: float, tb: float, tyaw: float) -> None:
    g = geometry_from_corners(det.corners, k, SIGN_SIZE_M)
    if g is None:
        return
    errors["range"].append(abs(g.range_m - tr) / tr)
    errors["bearing"].append(abs(wrap(g.bearing_rad - tb)))
    errors["ambiguous"].append(g.yaw_ambiguous)
    err = abs(wrap(g.sign_yaw_rad - tyaw))
    flipped = abs(wrap(2 * g.bearing_rad - g.sign_yaw_rad - tyaw))  # the other planar solution
    if not g.yaw_ambiguous:
        errors["wrong_flip"].append(flipped < err and abs(tyaw) > 0.2)
    errors["yaw"].append(min(err, flipped))
    # the corner noise each error implies, through the pose's sensitivity to it (geometry._sd_per_px)
    errors["corner_px"] += [abs(g.range_m - tr) / max(g.range_m_per_px, 1e-12),
                            abs(wrap(g.bearing_rad - tb)) / max(g.bearing_rad_per_px, 1e-12),
                            min(err, flipped) / max(g.sign_yaw_rad_per_px, 1e-12)]


def _nearest_fit_m(profile) -> float:
    """The distance from which the whole printed sheet (quiet zone included) fits the frame, seen head-on."""
    half = SIGN_SIZE_M / 2 * (code_modules("STRAIGHTON") + 8) / code_modules("STRAIGHTON")
    k = profile.intrinsics
    tan_v, tan_h = (k.height / 2) / k.fx, (k.width / 2) / k.fx
    above = SIGN_CENTRE_HEIGHT_M + half - profile.mount_height_m
    below = profile.mount_height_m - (SIGN_CENTRE_HEIGHT_M - half)
    return max(above / tan_v, below / tan_v, half / tan_h, 0.1)


def _write_fit(path, profile, stats, distances, yaws, per_cell, errors, args) -> dict:
    modules = code_modules("STRAIGHTON")
    nearest = _nearest_fit_m(profile)
    cells = []
    for cond, speed in (("clean", 0.0), ("degraded", 0.0), *TURN_RATES_RAD_S.items()):
        for d in distances:
            for y in yaws:
                cells.append({"condition": cond, "distance_m": d, "yaw_deg": y,
                              "px_per_module": profile.intrinsics.fx * (SIGN_SIZE_M / modules) / d,
                              "incidence_rad": math.radians(y), "speed_rad_s": speed,
                              "decoded": stats.get(("qrnav", cond, d, y), 0), "frames": per_cell})
    used = [c for c in cells if c["condition"] != "clean" and c["distance_m"] >= nearest]
    a, b, c, d = fit_detection(used)
    fit = {"a": a, "b": b, "c": c, "d": d,
           "range_fraction": float(np.percentile(errors["range"], 68.3)) if errors["range"] else 0.01,
           "bearing_rad": float(np.percentile(errors["bearing"], 68.3)) if errors["bearing"] else 0.005,
           "sign_yaw_rad": float(np.percentile(errors["yaw"], 68.3)) if errors["yaw"] else math.radians(10.0),
           "ambiguous_share": float(np.mean(errors["ambiguous"])) if errors["ambiguous"] else 1.0,
           "wrong_flip_share": float(np.mean(errors["wrong_flip"])) if errors["wrong_flip"] else 0.0,
           "fx_px": profile.intrinsics.fx,
           "corner_px": float(np.percentile(errors["corner_px"], 68.3)) if errors["corner_px"] else 0.8}
    provenance = {"command": "qrnav " + " ".join(sys.argv[1:]) if sys.argv and "qrnav" in sys.argv[0]
                  else f"qrnav bench perception --profile {profile.name} --seed {args.seed} --frames {per_cell} "
                       f"--fit {path}",
                  "seed": args.seed, "frames_per_cell": per_cell, "quick": bool(args.quick),
                  "created": datetime.date.today().isoformat(), "qrnav_prob": __version__,
                  "fitted_on": f"degraded and turning frames from {nearest:.2f} m (where the code fits the frame)",
                  "features": list(FEATURES)}
    Path(path).write_text(json.dumps({"profile": profile.name, "fit": fit, "provenance": provenance,
                                      "cells": cells}, indent=1))
    return fit

