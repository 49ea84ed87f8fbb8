"""The executor: the navigator's actions turned into motion, one controller for the robot and the simulator.

Each tick it takes the time, the wheel odometry pose, the belief's pose and
the latest lidar scan (robot frame), and returns a ``Command``: a velocity
(``cmd_vel``), or, with ``motion: nav2``, a Nav2 goal or behaviour to send
and a cancel. The ROS navigator node and the simulator both run it, with the
same timeouts and the same recovery.

- Wait: still, for its seconds.
- Rotate: closed on odometry (not timed), then the pause.
- DriveForward: with ``explore``, first turn to ``explore_direction`` of the
  scan; then ahead along the corridor's centre up to the distance, stopping
  short of anything ahead.
- DriveTo: the waypoints followed on the belief's pose by a gap-seeking local
  planner (velocity mode), or the last one sent to Nav2 (goal_pose and nav2
  modes); with nav2, rotations, forward drives and back-offs go to Nav2's
  behaviours too.
- Recovery: a drive that makes no progress with something ahead (or that
  Nav2 aborts) backs off, then tries again from there, with the gap-seeking
  preferring the other side; after ``max_replans`` tries the goal fails and
  the navigator is told (``status == "failed"``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..angles import wrap
from ..records import Pose2D, Scan
from ..settings import Settings, param
from .actions import Action, Cancel, DriveForward, DriveTo, Rotate, Wait, explore_direction

MOTION_MODES = ("velocity", "goal_pose", "nav2")
EXPLORE_FAN = np.linspace(-math.pi, math.pi, 16, endpoint=False)  # directions DriveForward may explore along
GAP_FAN = np.linspace(-1.5, 1.5, 21)  # the local planner's candidate directions, relative to the heading
SIDE_BEAMS = np.array([math.pi / 3, -math.pi / 3])  # left, right: centring in a corridor
AVOID_BEAMS = np.array([0.6, -0.6])


@dataclass(frozen=True)
class ExecutorConfig(Settings):
    motion: str = param("velocity", "velocity: the built-in local planner drives cmd_vel; goal_pose: drive goals "
                                    "to Nav2's goal_pose topic, looks by cmd_vel; nav2: drive goals to "
                                    "NavigateToPose, looks and drives to Nav2's behaviours", choices=MOTION_MODES)
    cruise_speed_m_s: float = param(0.3, "cruise speed (the Create 3 drives 0.306 m/s in safe mode)", unit="m/s",
                                    lo=0.05, hi=0.46)
    max_turn_rad_s: float = param(1.5, "largest turn rate commanded (the Create 3: 1.9 rad/s)", unit="rad/s",
                                  lo=0.1, hi=1.9)
    waypoint_tolerance_m: float = param(0.25, "a waypoint on the way is reached this close", unit="m", lo=0.01)
    goal_tolerance_m: float = param(0.12, "the last waypoint is reached this close", unit="m", lo=0.01, live=True)
    yaw_tolerance_rad: float = param(0.05, "final heading tolerance of a drive", unit="rad", lo=0.001)
    rotate_tolerance_rad: float = param(0.02, "a rotation is done within this of its angle", unit="rad", lo=0.001)
    stop_clearance_m: float = param(0.45, "a forward drive stops with less than this free ahead", unit="m", lo=0.1)
    slow_clearance_m: float = param(0.9, "the local planner slows down and steers away below this", unit="m",
                                    lo=0.2)
    goal_timeout_factor: float = param(3.0, "a drive times out after this many times its length at cruise speed",
                                       lo=1.0)
    goal_timeout_margin_s: float = param(60.0, "... plus this, and never sooner", unit="s", lo=1.0)
    stall_timeout_s: float = param(8.0, "no progress for this long with something ahead: blocked", unit="s",
                                   lo=1.0)
    backoff_m: float = param(0.3, "a blocked drive backs off this far before trying again", unit="m", lo=0.0)
    backoff_speed_m_s: float = param(0.1, "... at this speed", unit="m/s", lo=0.01, hi=0.46)
    max_replans: int = param(2, "tries after a blocked drive before the goal fails", lo=0)
    robot_radius_m: float = param(0.17, "the robot's footprint: anything nearer its path than this blocks it",
                                  unit="m", lo=0.05, hi=1.0)
    footprint_margin_m: float = param(0.05, "... plus this", unit="m", lo=0.0, hi=0.5)

    @property
    def lane_half_width_m(self) -> float:
        """Half the width of the lane the robot sweeps: a return inside it ahead stops a drive."""
        return self.robot_radius_m + self.footprint_margin_m


@dataclass(frozen=True)
class NavGoal:
    """A pose for Nav2's NavigateToPose (map frame)."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class Behaviour:
    """A Nav2 behaviour: 'spin' (angle, rad), 'drive_on_heading' (distance, m), 'backup' (distance, m)."""

    name: str
    amount: float
    speed: float


@dataclass(frozen=True)
class Command:
    """What the executor wants this tick: a velocity, and in nav2 mode a goal or behaviour to start or a cancel."""

    v: float = 0.0
    w: float = 0.0
    goal: NavGoal | None = None
    behaviour: Behaviour | None = None
    cancel: bool = False


STOP = Command()


def _clamp(x: float, limit: float) -> float:
    return min(max(float(x), -limit), limit)


class Executor:
    """Runs one plan (a list of actions) at a time; ``status`` says idle, running, done or failed."""

    def __init__(self, config: ExecutorConfig | None = None):
        self.cfg = config or ExecutorConfig()
        self.queue: deque = deque()
        self.current: Action | None = None
        self.status = "idle"
        self.events: list[tuple[float, str]] = []
        self._p: dict = {}
        self._remote = False  # a Nav2 goal or behaviour is running
        self._remote_result: bool | None = None
        self._cancel_pending = False  # the next command cancels the running Nav2 goal or behaviour

    @property
    def lane_half_width_m(self) -> float:
        """Half the width of the lane the robot sweeps (``ExecutorConfig.lane_half_width_m``)."""
        return self.cfg.lane_half_width_m

    # -- plans ---------------------------------------------------------------------------------------
    def set_plan(self, actions, t: float = 0.0) -> bool:
        """Replace the plan; True when a running Nav2 goal or behaviour must be cancelled (the next step says so)."""
        cancel = self._remote
        self.queue = deque(a for a in actions if not isinstance(a, Cancel))
        self.current = None
        self._remote = False
        self._remote_result = None
        self._cancel_pending = cancel
        self.status = "running" if self.queue else "idle"
        return cancel

    def cancel(self, t: float = 0.0) -> bool:
        return self.set_plan([], t)

    def remote_result(self, succeeded: bool) -> None:
        """Nav2's verdict on the goal or behaviour it was given."""
        if self._remote:
            self._remote_result = bool(succeeded)

    # -- the tick ---------------------------------------------------------------------------------------
    def step(self, t: float, odom: Pose2D | None, pose: np.ndarray, scan: Scan | None) -> Command:
        """This tick's command. Sets ``status`` to 'done' when the plan empties, 'failed' when a goal fails."""
        cancel, self._cancel_pending = self._cancel_pending, False
        cmd = self._step(t, odom, pose, scan)
        return Command(cmd.v, cmd.w, cmd.goal, cmd.behaviour, True) if cancel else cmd

    def _step(self, t, odom, pose, scan) -> Command:
        if self.current is None:
            if not self.queue:
                if self.status == "running":
                    self.status = "done"
                return STOP
            self.current = self.queue.popleft()
            self._p = {"t0": t, "odom0": odom, "tries": 0}
        a = self.current
        if isinstance(a, Wait):
            return self._finish_if(t - self._p["t0"] >= a.seconds)
        if isinstance(a, Rotate):
            return self._rotate(t, a, odom)
        if isinstance(a, DriveForward):
            return self._forward(t, a, odom, scan)
        if isinstance(a, DriveTo):
            return self._drive_to(t, a, pose, odom, scan)
        raise TypeError(f"unknown action {a!r}")

    def _finish_if(self, done: bool, cmd: Command = STOP) -> Command:
        if done:
            self.current = None
            return STOP
        return cmd

    def _fail(self, t: float, why: str) -> Command:
        self.events.append((t, f"goal failed: {why}"))
        self.current, self.queue, self.status = None, deque(), "failed"
        return STOP

    @staticmethod
    def _turned(odom: Pose2D | None, start: Pose2D | None) -> float:
        return 0.0 if odom is None or start is None else wrap(odom.yaw - start.yaw)

    @staticmethod
    def _travelled(odom: Pose2D | None, start: Pose2D | None) -> float:
        return 0.0 if odom is None or start is None else math.hypot(odom.x - start.x, odom.y - start.y)

    # -- rotations -------------------------------------------------------------------------------------
    def _rotate(self, t: float, a: Rotate, odom: Pose2D | None) -> Command:
        p = self._p
        if "rotated" not in p:
            if self.cfg.motion == "nav2":
                result = self._remote_step(Behaviour("spin", a.angle_rad, a.speed_rad_s))
                if result is None:
                    return STOP if "sent" in p else self._sent(Behaviour("spin", a.angle_rad, a.speed_rad_s))
                p["rotated"] = t
            else:
                turned = self._turned(odom, p["odom0"])
                remaining = a.angle_rad - turned
                timed_out = t - p["t0"] > abs(a.angle_rad) / max(a.speed_rad_s, 0.1) * 3 + 5.0
                overshot = np.sign(remaining) != np.sign(a.angle_rad) and abs(turned) > 0.1
                if abs(remaining) < self.cfg.rotate_tolerance_rad or overshot or timed_out or odom is None:
                    p["rotated"] = t
                else:  # proportional near the end, so that a 10 Hz tick does not overshoot
                    speed = min(a.speed_rad_s, self.cfg.max_turn_rad_s, max(4.0 * abs(remaining), 0.2))
                    return Command(0.0, math.copysign(speed, remaining))
        return self._finish_if(t - p["rotated"] >= a.pause_s)

    # -- relative drives ---------------------------------------------------------------------------------
    def _forward(self, t: float, a: DriveForward, odom: Pose2D | None, scan: Scan | None) -> Command:
        p = self._p
        if a.around and not a.explore:
            return self._forward_around(t, a, odom, scan)
        if "open" not in p:  # where exploring goes on: ahead, else the most open side (the scan)
            p["open"] = explore_direction(EXPLORE_FAN, scan.free_along(EXPLORE_FAN, self.lane_half_width_m)) \
                if (a.explore and scan) else 0.0
        if abs(p["open"]) > 0.05 and "turned" not in p:
            turned = self._turned(odom, p["odom0"])
            remaining = p["open"] - turned
            if abs(remaining) > 0.05 and t - p["t0"] < 30.0 and odom is not None:
                return Command(0.0, _clamp(2.0 * remaining, self.cfg.max_turn_rad_s))
            p["turned"] = True
            p["odom0"], p["t1"] = odom, t
        travelled = self._travelled(odom, p["odom0"])
        ahead = float(scan.free_along(0.0, self.lane_half_width_m)[0]) if scan else math.inf
        limit = 4 * a.distance_m / self.cfg.cruise_speed_m_s + 10
        if travelled >= a.distance_m or ahead < self.cfg.stop_clearance_m or t - p.get("t1", p["t0"]) > limit \
                or odom is None:
            return self._finish_if(True)
        w = 0.0
        if a.explore and scan is not None:  # keep to the corridor's centre
            left, right = np.minimum(scan.clearances(SIDE_BEAMS, 0.1), 2.0)
            w = _clamp(0.8 * (left - right), 0.6)
        return Command(min(self.cfg.cruise_speed_m_s, 0.5 * ahead), w)

    def _forward_around(self, t: float, a: DriveForward, odom: Pose2D | None, scan: Scan | None) -> Command:
        """A relative drive past obstacles: the goal drive's local planner, on odometry, to the point ahead."""
        p = self._p
        if odom is None:
            return self._finish_if(True)
        if "ahead" not in p:
            p["odom0"] = p["odom0"] or odom
            o = p["odom0"]
            goal = (o.x + a.distance_m * math.cos(o.yaw), o.y + a.distance_m * math.sin(o.yaw))
            p["ahead"] = DriveTo((goal,), o.yaw, "", "")
            # a detour is short: a drive that has not arrived in twice its time is blocked for good
            p["limit_s"] = 2.0 * a.distance_m / self.cfg.cruise_speed_m_s + 15.0
            p["deadline"] = t + p["limit_s"]
        return self._drive_to(t, p["ahead"], np.array([odom.x, odom.y, odom.yaw]), odom, scan, local=True)

    # -- goals ------------------------------------------------------------------------------------------
    def _drive_to(self, t: float, a: DriveTo, pose: np.ndarray, odom: Pose2D | None, scan: Scan | None,
                  local: bool = False) -> Command:
        """``local``: ``a`` is in the odometry frame (``pose`` is the odometry's), driven by the built-in local
        planner whatever the motion mode."""
        p = self._p
        if "backoff" in p:
            return self._backing_off(t, a, odom, local)
        if self.cfg.motion in ("nav2", "goal_pose") and not local:
            return self._drive_to_nav2(t, a, pose)
        if "limit_s" not in p:  # the goal's time limit, from its length when it starts
            length = sum(math.dist(u, v) for u, v in zip(a.waypoints, a.waypoints[1:], strict=False))
            length += math.dist(pose[:2], a.waypoints[0]) if len(pose) >= 2 else 0.0
            p["limit_s"] = max(self.cfg.goal_timeout_margin_s, self.cfg.goal_timeout_factor * length /
                               self.cfg.cruise_speed_m_s + self.cfg.goal_timeout_margin_s)
        limit = p["limit_s"]
        p.setdefault("deadline", t + limit)
        if t > p["deadline"]:
            return self._fail(t, f"no arrival at ({a.waypoints[-1][0]:.2f}, {a.waypoints[-1][1]:.2f}) in "
                                 f"{limit:.0f} s")
        wp = p.setdefault("wp", 0)
        if wp < len(a.waypoints):
            tx, ty = a.waypoints[wp]
            dx, dy = tx - pose[0], ty - pose[1]
            dist = math.hypot(dx, dy)
            last = wp == len(a.waypoints) - 1
            if dist < (self.cfg.goal_tolerance_m if last else self.cfg.waypoint_tolerance_m):
                p["wp"] += 1
                p.pop("best", None)
                return STOP
            if self._stalled(t, dist, scan):
                return self._start_backoff(t, a, odom, local)
            err = wrap(math.atan2(dy, dx) - pose[2])
            if scan is not None:
                err = self._free_direction(err, dist, scan, p.get("side", 1.0))
            if abs(err) > 0.6:
                return Command(0.0, _clamp(2.0 * err, self.cfg.max_turn_rad_s))
            v = min(self.cfg.cruise_speed_m_s, 0.8 * dist + 0.05)
            return self._avoid(v, 2.0 * err, scan)
        err = wrap(a.yaw - pose[2])
        if abs(err) < self.cfg.yaw_tolerance_rad:
            return self._finish_if(True)
        return Command(0.0, _clamp(2.0 * err, self.cfg.max_turn_rad_s))

    def _stalled(self, t: float, dist: float, scan: Scan | None) -> bool:
        """No progress toward the waypoint for stall_timeout_s while something is close ahead."""
        p = self._p
        best = p.get("best")
        if best is None or dist < best[0] - 0.1:
            p["best"] = (dist, t)
            return False
        blocked = scan is not None and \
            float(scan.free_along(0.0, self.lane_half_width_m)[0]) < self.cfg.slow_clearance_m
        return blocked and t - best[1] > self.cfg.stall_timeout_s

    def _start_backoff(self, t: float, a: DriveTo, odom: Pose2D | None, local: bool = False) -> Command:
        p = self._p
        p["tries"] += 1
        if p["tries"] > self.cfg.max_replans:
            return self._fail(t, f"blocked on the way to ({a.waypoints[-1][0]:.2f}, {a.waypoints[-1][1]:.2f}) "
                                 f"after {self.cfg.max_replans} tries")
        self.events.append((t, f"blocked: backing off {self.cfg.backoff_m:.2f} m and trying again "
                               f"({p['tries']} of {self.cfg.max_replans})"))
        p["backoff"] = (odom, t)
        p["side"] = -p.get("side", 1.0)  # the gap-seeking prefers the other side next time
        p.pop("best", None)
        if self.cfg.motion in ("nav2", "goal_pose") and not local:
            self._remote = False
            return Command(cancel=True)
        return STOP

    def _backing_off(self, t: float, a: DriveTo, odom: Pose2D | None, local: bool = False) -> Command:
        p = self._p
        start, t0 = p["backoff"]
        if self.cfg.motion == "nav2" and not local:
            behaviour = Behaviour("backup", self.cfg.backoff_m, self.cfg.backoff_speed_m_s)
            result = self._remote_step(behaviour)
            if result is None:
                return STOP if "sent" in p else self._sent(behaviour)
            done = True
        else:
            done = self._travelled(odom, start) >= self.cfg.backoff_m or odom is None or \
                t - t0 > 3 * self.cfg.backoff_m / self.cfg.backoff_speed_m_s + 2
        if done:
            del p["backoff"]
            p.pop("sent", None)
            p["deadline"] = p.get("deadline", t) + (t - t0)
            return STOP
        return Command(-self.cfg.backoff_speed_m_s, 0.0)

    def _drive_to_nav2(self, t: float, a: DriveTo, pose: np.ndarray) -> Command:
        goal = NavGoal(a.waypoints[-1][0], a.waypoints[-1][1], a.yaw)
        if "sent" not in self._p:
            return self._sent(goal)
        result = self._remote_step(goal)
        if result is None:
            return STOP
        if result:
            return self._finish_if(True)
        return self._start_backoff(t, a, None)

    def _sent(self, what) -> Command:
        """Start a Nav2 goal or behaviour and wait for its result."""
        self._p["sent"] = what
        self._remote, self._remote_result = True, None
        return Command(goal=what) if isinstance(what, NavGoal) else Command(behaviour=what)

    def _remote_step(self, what) -> bool | None:
        """The result of the Nav2 goal or behaviour sent for ``what`` (None while it runs)."""
        if self._p.get("sent") != what or self._remote_result is None:
            return None
        result, self._remote_result, self._remote = self._remote_result, None, False
        del self._p["sent"]
        return result

    def _free_direction(self, err: float, dist: float, scan: Scan, side: float) -> float:
        """A gap-seeking local planner: the free direction (scan) closest to the goal direction."""
        need = min(1.0, dist)
        if float(scan.free_along(err, self.lane_half_width_m)[0]) >= min(need, 1.5):
            return err
        clear = np.minimum(scan.free_along(GAP_FAN, self.lane_half_width_m), 1.5)
        ok = clear >= need
        if not ok.any():
            return float(GAP_FAN[int(np.argmax(clear))])
        cand = GAP_FAN[ok]
        # ties (a gap either side) go to the preferred side: after a blocked try, the other one
        return float(cand[int(np.argmin(np.abs(cand - err) - 1e-3 * side * cand))])

    def _avoid(self, v: float, w: float, scan: Scan | None) -> Command:
        """Slow down near anything ahead, steer to the freer side."""
        if scan is not None:
            ahead = min(float(scan.free_along(0.0, self.lane_half_width_m)[0]), 1.5)
            left, right = scan.free_along(AVOID_BEAMS, self.lane_half_width_m)
            if ahead < self.cfg.slow_clearance_m:
                v = min(v, max(0.0, 0.4 * (ahead - 0.2)))
                w += 1.2 * (1.0 if left >= right else -1.0) * (self.cfg.slow_clearance_m - ahead)
        return Command(min(max(v, 0.0), self.cfg.cruise_speed_m_s), _clamp(w, self.cfg.max_turn_rad_s))
