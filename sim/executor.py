"""The simulator's goal executor: plays Nav2 and the discovery node, driving on the belief.

DriveTo follows its waypoints with the *estimated* pose (never the truth);
DriveForward and Rotate are relative moves measured by wheel odometry. A
simple local planner (lidar beams from the world: walls and obstacles) slows
down, steers around discs and follows corridor centres, so the odometry sees
the detours.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from qrnav_prob.angles import wrap
from qrnav_prob.navigation.actions import Cancel, DriveForward, DriveTo, Rotate, Wait, explore_direction

from .kinematics import MAX_SPEED_M_S
from .world import SimWorld

SPEED = 0.3  # [m/s] cruise
WAYPOINT_TOL_M = 0.25
GOAL_TOL_M = 0.12
YAW_TOL_RAD = 0.05
# lidar beams (relative to the heading) the local planner reads, each set in one vectorised call
FAN = np.linspace(-1.5, 1.5, 21)
AHEAD_BEAMS = np.array([-0.25, 0.0, 0.25])
AVOID_BEAMS = np.array([0.6, -0.6])
FORWARD_BEAMS = np.array([0.0, math.pi / 3, -math.pi / 3])  # ahead, left, right


def _clamp(x: float, limit: float) -> float:
    return min(max(float(x), -limit), limit)


class GoalExecutor:
    def __init__(self, world: SimWorld):
        self.world = world
        self.queue: deque = deque()
        self.current = None
        self._progress: dict = {}
        self.status = "idle"  # idle | running | done | failed

    def set_plan(self, actions) -> None:
        self.queue = deque(a for a in actions if not isinstance(a, Cancel))
        self.current = None
        self.status = "running" if self.queue else "idle"

    def cancel(self) -> None:
        self.set_plan([])

    def step(self, belief_pose: np.ndarray) -> tuple[float, float]:
        """(v, w) for this tick. Sets status to 'done' when the plan empties, 'failed' on a timeout."""
        if self.current is None:
            if not self.queue:
                if self.status == "running":
                    self.status = "done"
                return 0.0, 0.0
            self.current = self.queue.popleft()
            self._progress = {"t0": self.world.t, "odom0": self.world.odom.pose.copy(), "wp": 0}
        a = self.current
        if isinstance(a, Wait):
            return self._finish_if(self.world.t - self._progress["t0"] >= a.seconds)
        if isinstance(a, Rotate):
            return self._rotate(a)
        if isinstance(a, DriveForward):
            return self._forward(a)
        if isinstance(a, DriveTo):
            return self._drive_to(a, belief_pose)
        raise TypeError(f"unknown action {a!r}")

    def _finish_if(self, done: bool, v: float = 0.0, w: float = 0.0):
        if done:
            self.current = None
            return 0.0, 0.0
        return v, w

    def _rotate(self, a: Rotate):
        p = self._progress
        turned = wrap(self.world.odom.pose[2] - p["odom0"][2])
        if "rotated" not in p:
            remaining = a.angle_rad - turned
            if abs(remaining) < 0.02 or (np.sign(remaining) != np.sign(a.angle_rad) and abs(turned) > 0.1):
                p["rotated"] = self.world.t
            else:
                step = min(a.speed_rad_s, abs(remaining) / self.world.cfg.dt_s)
                return 0.0, math.copysign(step, remaining)
        return self._finish_if(self.world.t - p["rotated"] >= a.pause_s)

    def _forward(self, a: DriveForward):
        p = self._progress
        if "open" not in p and not a.explore:
            p["open"] = 0.0
        if "open" not in p:  # first turn to where exploring goes on (lidar): ahead, else the most open side
            angles = np.linspace(-math.pi, math.pi, 16, endpoint=False)
            p["open"] = explore_direction(angles, self.world.clearances(angles, 12.0))
        if abs(p["open"]) > 0.05 and "turned" not in p:
            turned = wrap(self.world.odom.pose[2] - p["odom0"][2])
            remaining = p["open"] - turned
            if abs(remaining) > 0.05:
                return 0.0, _clamp(2.0 * remaining, 1.5)
            p["turned"] = True
            p["odom0"] = self.world.odom.pose.copy()
        o = self.world.odom.pose
        travelled = math.hypot(o[0] - p["odom0"][0], o[1] - p["odom0"][1])
        ahead, left, right = self.world.clearances(FORWARD_BEAMS, 3.0)
        left, right = min(left, 2.0), min(right, 2.0)
        if travelled >= a.distance_m or ahead < 0.45 or self.world.t - p["t0"] > 4 * a.distance_m / SPEED + 10:
            return self._finish_if(True)
        w = _clamp(0.8 * (left - right), 0.6) if a.explore else 0.0  # keep to the corridor centre
        return min(SPEED, 0.5 * ahead), w

    def _drive_to(self, a: DriveTo, pose: np.ndarray):
        p = self._progress
        limit = 3.0 * sum(math.dist(u, v) for u, v in zip(a.waypoints, a.waypoints[1:], strict=False)) / SPEED
        if self.world.t - p["t0"] > max(60.0, limit + 60.0):
            self.current, self.queue, self.status = None, deque(), "failed"
            return 0.0, 0.0
        wp = p["wp"]
        if wp < len(a.waypoints):
            tx, ty = a.waypoints[wp]
            dx, dy = tx - pose[0], ty - pose[1]
            dist = math.hypot(dx, dy)
            last = wp == len(a.waypoints) - 1
            if dist < (GOAL_TOL_M if last else WAYPOINT_TOL_M):
                p["wp"] += 1
                return 0.0, 0.0
            err = wrap(math.atan2(dy, dx) - pose[2])
            # one lidar read per step: the goal direction, then the local planner's beams (capped as each needs)
            scan = self.world.clearances(np.concatenate([[err], AHEAD_BEAMS, AVOID_BEAMS]), 2.0)
            err = self._free_direction(err, dist, min(float(scan[0]), 1.5))
            if abs(err) > 0.6:
                return 0.0, _clamp(2.0 * err, 1.5)
            v = min(SPEED, 0.8 * dist + 0.05)
            w = 2.0 * err
            return self._avoid(v, w, min(float(scan[1:4].min()), 1.5), float(scan[4]), float(scan[5]))
        err = wrap(a.yaw - pose[2])
        if abs(err) < YAW_TOL_RAD:
            return self._finish_if(True)
        return 0.0, _clamp(2.0 * err, 1.5)

    def _free_direction(self, err: float, dist: float, toward_goal: float) -> float:
        """A gap-seeking local planner: the free direction (lidar) closest to the goal direction."""
        need = min(1.0, dist)
        if toward_goal >= need:
            return err
        clear = self.world.clearances(FAN, 1.5)
        ok = clear >= need
        if not ok.any():
            return float(FAN[int(np.argmax(clear))])
        cand = FAN[ok]
        return float(cand[int(np.argmin(np.abs(cand - err)))])

    @staticmethod
    def _avoid(v: float, w: float, ahead: float, left: float, right: float):
        """Local planner: slow down near anything ahead, steer to the freer side."""
        if ahead < 0.9:
            v = min(v, max(0.0, 0.4 * (ahead - 0.2)))
            w += 1.2 * (1.0 if left >= right else -1.0) * (0.9 - ahead)
        return min(max(v, 0.0), MAX_SPEED_M_S), _clamp(w, 1.5)
