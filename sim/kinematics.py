"""Unicycle kinematics and drifting wheel odometry (pure numpy, exact-value tested).

The odometry's error follows an odometry profile (``qrnav_prob.profiles.odometry``): a scale error of
distance and one of turns drawn once per run (a wheel diameter, a wheelbase: UMBmark's systematic errors),
plus random walks in distance, turn and heading that grow with the square root of what was driven.
"""

from __future__ import annotations

import math

import numpy as np

from qrnav_prob.angles import wrap
from qrnav_prob.profiles.odometry import OdometryProfile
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


class WheelOdometry:
    """Integrates the true motion with the profile's drift, in its own frame starting at (0, 0, 0)."""

    def __init__(self, profile: OdometryProfile, rng: np.random.Generator):
        self.profile = profile
        self.rng = rng
        self.pose = np.zeros(3)
        # the systematic part, fixed for the run
        self.scale = 1.0 + profile.scale_sigma * float(rng.standard_normal())
        self.turn_scale = 1.0 + profile.turn_scale_sigma * float(rng.standard_normal())

    def measure(self, true_before: np.ndarray, true_after: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The odometry (before, after) for a true motion step."""
        x0, y0, t0 = (float(v) for v in true_before)  # (Python floats: the same doubles, faster arithmetic)
        x1, y1, t1 = (float(v) for v in true_after)
        dx, dy = x1 - x0, y1 - y0
        c, s = math.cos(t0), math.sin(t0)
        fwd, lat = c * dx + s * dy, -s * dx + c * dy
        dth = wrap(t1 - t0)
        dist = math.hypot(fwd, lat)
        p = self.profile
        n0, n1, n2 = self.rng.standard_normal(3).tolist()
        fwd = fwd * self.scale + p.trans_walk * math.sqrt(dist) * math.copysign(1.0, fwd) * n0
        lat *= self.scale
        dth = dth * self.turn_scale + p.turn_walk * math.sqrt(abs(dth)) * n1 + p.heading_walk * math.sqrt(dist) * n2
        before = self.pose.copy()
        bx, by, bt = before.tolist()
        c2, s2 = math.cos(bt), math.sin(bt)
        self.pose = np.array([bx + c2 * fwd - s2 * lat, by + s2 * fwd + c2 * lat, wrap(bt + dth)])
        return before, self.pose.copy()


def increment(before: np.ndarray, after: np.ndarray, t0: float, t1: float) -> OdometryIncrement:
    """The odometry message of a step, its poses in Python floats (as a ROS message's; the same doubles)."""
    return OdometryIncrement(Pose2D(*before.tolist()), Pose2D(*after.tolist()), t0, t1)
