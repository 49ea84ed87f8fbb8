"""Messages to the core's records and back: poses, covariances, scans in the robot frame, particles, sightings.

Plain functions over message fields, so that they are tested without a ROS
graph; every problem raises InputError naming the topic and what is wrong.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..angles import wrap
from ..errors import InputError
from ..records import Belief, Pose2D, Scan, Sighting

MAX_SIGHTINGS_MESSAGE_BYTES = 65536
MAX_SIGHTINGS_PER_MESSAGE = 32
MAX_JSON_NESTING = 8


def yaw_of(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def set_yaw(q, yaw: float) -> None:
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def stamp_seconds(stamp) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def covariance_3x3(cov36) -> np.ndarray:
    """(x, y, yaw) covariance out of a 6x6 ROS pose covariance."""
    c = np.asarray(cov36, float).reshape(6, 6)
    return c[np.ix_([0, 1, 5], [0, 1, 5])]


def covariance_6x6(cov3: np.ndarray) -> list[float]:
    out = np.zeros((6, 6))
    out[np.ix_([0, 1, 5], [0, 1, 5])] = cov3
    return [float(v) for v in out.ravel()]


def belief_covariance(poses: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of the whole belief (as AMCL publishes), yaw circular: not the top mode's."""
    if len(poses) == 0:
        return np.zeros(3), np.diag([1e4, 1e4, math.pi**2])
    w = weights / weights.sum()
    yaw = math.atan2(float(w @ np.sin(poses[:, 2])), float(w @ np.cos(poses[:, 2])))
    mean = np.array([float(w @ poses[:, 0]), float(w @ poses[:, 1]), yaw])
    d = np.column_stack([poses[:, 0] - mean[0], poses[:, 1] - mean[1], wrap(poses[:, 2] - yaw)])
    cov = (d * w[:, None]).T @ d
    return mean, cov + 1e-9 * np.eye(3)


def weighted_resample(poses: np.ndarray, weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n particles drawn by their weights (systematic): a picture of the belief without zero-weight particles."""
    if len(poses) == 0:
        return poses
    w = weights / weights.sum()
    positions = (rng.random() + np.arange(n)) / n
    idx = np.minimum(np.searchsorted(np.cumsum(w), positions, side="right"), len(w) - 1)
    return poses[idx]


def scan_to_robot(msg, yaw_offset_rad: float, topic: str = "scan") -> Scan:
    """A LaserScan turned into the robot frame (base_link): its beams rotated by the lidar's mounting yaw."""
    ranges = np.asarray(msg.ranges, float)
    if len(ranges) == 0:
        raise InputError(topic, "empty scan")
    if not (math.isfinite(msg.angle_min) and math.isfinite(msg.angle_increment) and msg.angle_increment != 0):
        raise InputError(topic, f"angle_min {msg.angle_min} / increment {msg.angle_increment}")
    rmax = float(msg.range_max) if math.isfinite(msg.range_max) and msg.range_max > 0 else 12.0
    rmin = float(msg.range_min) if math.isfinite(msg.range_min) else 0.0
    ranges = np.where((ranges < rmin) | np.isnan(ranges), np.nan, ranges)  # no reading
    return Scan(float(wrap(msg.angle_min + yaw_offset_rad)), float(msg.angle_increment), ranges, min(rmax, 100.0),
                stamp_seconds(msg.header.stamp))


def parse_frame(text: str, stamp: float, topic: str = "sightings") -> tuple[list[Sighting], list[str]]:
    """The camera node's JSON to (Sighting records, every payload decoded in the frame); InputError otherwise.

    Bounded before parsing: the message's size, its nesting (json.loads recurses: 100000 nested brackets raised
    RecursionError), and the records per message. ``payloads`` (optional) lists what the reader decoded, poses
    or not; without it, the sightings' payloads.
    """
    if len(text) > MAX_SIGHTINGS_MESSAGE_BYTES:
        raise InputError(topic, f"message of {len(text)} characters (at most {MAX_SIGHTINGS_MESSAGE_BYTES})")
    depth = peak = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            peak = max(peak, depth)
            if peak > MAX_JSON_NESTING:
                raise InputError(topic, f"nested deeper than {MAX_JSON_NESTING} levels")
        elif ch in "]}":
            depth -= 1
    try:
        data = json.loads(text)
        items = data["sightings"]
        if not isinstance(items, list):
            raise TypeError("'sightings' is not a list")
        if len(items) > MAX_SIGHTINGS_PER_MESSAGE:
            raise InputError(topic, f"{len(items)} sightings in one message (at most {MAX_SIGHTINGS_PER_MESSAGE})")
        records = [Sighting(payload=s["payload"], range_m=float(s["range_m"]), bearing_rad=float(s["bearing_rad"]),
                            range_sigma_m=float(s["range_sigma_m"]), bearing_sigma_rad=float(s["bearing_sigma_rad"]),
                            sign_yaw_rad=None if s.get("sign_yaw_rad") is None else float(s["sign_yaw_rad"]),
                            sign_yaw_sigma_rad=float(s.get("sign_yaw_sigma_rad", 0.2)),
                            yaw_ambiguous=s.get("yaw_ambiguous", True), stamp=stamp) for s in items]
        payloads = data.get("payloads", [z.payload for z in records])
        if not isinstance(payloads, list) or len(payloads) > MAX_SIGHTINGS_PER_MESSAGE \
                or not all(isinstance(p, str) and len(p) <= 256 for p in payloads):
            raise TypeError(f"'payloads' must be a list of at most {MAX_SIGHTINGS_PER_MESSAGE} strings")
        return records, payloads
    except InputError:
        raise
    except (ValueError, KeyError, TypeError, AttributeError, RecursionError, OverflowError) as exc:
        raise InputError(topic, f"unreadable message ({type(exc).__name__}: {str(exc)[:120]})") from None


def sightings_json(stamp: float, sightings: list[Sighting], payloads: list[str] | None = None) -> str:
    """One frame's message: its sightings and, when given, every payload decoded in it (poses or not)."""
    extra = {} if payloads is None else {"payloads": list(payloads)}
    return json.dumps({"stamp": stamp, **extra, "sightings": [
        {"payload": z.payload, "range_m": z.range_m, "bearing_rad": z.bearing_rad, "sign_yaw_rad": z.sign_yaw_rad,
         "yaw_ambiguous": z.yaw_ambiguous, "range_sigma_m": z.range_sigma_m, "bearing_sigma_rad": z.bearing_sigma_rad,
         "sign_yaw_sigma_rad": z.sign_yaw_sigma_rad} for z in sightings]})


def compose_odometry(pose: Pose2D, odom_then: Pose2D, odom_now: Pose2D) -> Pose2D:
    """``pose`` (map frame, at the time of odom_then) moved by the odometry between then and now."""
    dx, dy = odom_now.x - odom_then.x, odom_now.y - odom_then.y
    c, s = math.cos(odom_then.yaw), math.sin(odom_then.yaw)
    fwd, lat = c * dx + s * dy, -s * dx + c * dy
    c2, s2 = math.cos(pose.yaw), math.sin(pose.yaw)
    return Pose2D(pose.x + c2 * fwd - s2 * lat, pose.y + s2 * fwd + c2 * lat,
                  wrap(pose.yaw + wrap(odom_now.yaw - odom_then.yaw)))


def top_hypotheses(belief: Belief, n: int = 5) -> dict[str, float]:
    order = np.argsort(-belief.distribution)[:n]
    return {belief.state_names[i]: round(float(belief.distribution[i]), 4) for i in order
            if belief.distribution[i] > 0}
