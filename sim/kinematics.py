"""Unicycle kinematics and drifting wheel odometry (pure numpy, exact-value tested)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qrnav_prob.angles import wrap
from qrnav_prob.config import require
from qrnav_prob.records import OdometryIncrement, Pose2D

MAX_SPEED_M_S = 0.306  # TurtleBot4 with safety on
MAX_TURN_RAD_S = 1.9


def unicycle_step(pose: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    """Exact integration of (v, w) over dt (arc of a circle; straight line when w == 0)."""
    x, y, th = pose
    if abs(w) < 1e-9:
        return np.array([x + v * dt * math.cos(th), y + v * dt * math.sin(th), wrap(th)])
    r = v / w
    th2 = th + w * dt
    return np.array([x + r * (math.sin(th2) - math.sin(th)), y - r * (math.cos(th2) - math.cos(th)), wrap(th2)])


@dataclass(frozen=True)
class OdometryNoise:
    """Wheel odometry drift, as fractions of each step (Create3-like defaults).

    A Create3 on a smooth floor drifts about 1-2% of distance and a degree or
    two per turn; these defaults are at the upper end of that range.
    """

    trans_fraction: float = 0.02  # 1-sigma distance error per metre travelled
    rot_fraction: float = 0.02  # 1-sigma heading error per radian turned
    rot_per_m: float = 0.01  # 1-sigma heading error per metre travelled [rad/m]

    def __post_init__(self):
        for name in ("trans_fraction", "rot_fraction", "rot_per_m"):
            require("odometry_noise", name, getattr(self, name), getattr(self, name) >= 0, "must be >= 0")


class WheelOdometry:
    """Integrates the true motion with drift, in its own frame starting at (0, 0, 0)."""

    def __init__(self, noise: OdometryNoise, rng: np.random.Generator):
        self.noise = noise
        self.rng = rng
        self.pose = np.zeros(3)

    def measure(self, true_before: np.ndarray, true_after: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The odometry (before, after) for a true motion step; noise grows with the step."""
        dx, dy = true_after[0] - true_before[0], true_after[1] - true_before[1]
        c, s = math.cos(true_before[2]), math.sin(true_before[2])
        fwd, lat = c * dx + s * dy, -s * dx + c * dy
        dth = wrap(true_after[2] - true_before[2])
        dist = math.hypot(fwd, lat)
        n = self.noise
        fwd *= 1 + n.trans_fraction * self.rng.standard_normal()
        dth += (n.rot_fraction * abs(dth) + n.rot_per_m * dist) * self.rng.standard_normal()
        before = self.pose.copy()
        c2, s2 = math.cos(before[2]), math.sin(before[2])
        self.pose = np.array([before[0] + c2 * fwd - s2 * lat, before[1] + s2 * fwd + c2 * lat,
                              wrap(before[2] + dth)])
        return before, self.pose.copy()


def increment(before: np.ndarray, after: np.ndarray, t0: float, t1: float) -> OdometryIncrement:
    return OdometryIncrement(Pose2D(*before), Pose2D(*after), t0, t1)
