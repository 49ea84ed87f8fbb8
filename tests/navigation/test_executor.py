"""The executor, the one controller of the robot and the simulator, on scripted odometry and scans."""

import math

import numpy as np
import pytest

from qrnav_prob.navigation.actions import DriveForward, DriveTo, Rotate, Wait
from qrnav_prob.navigation.executor import Executor, ExecutorConfig, NavGoal
from qrnav_prob.records import Pose2D, Scan

FREE = Scan(-math.pi, 2 * math.pi / 180, np.full(180, np.inf), 12.0)


def wall_ahead(distance: float) -> Scan:
    angles = -math.pi + 2 * math.pi / 180 * np.arange(180)
    ranges = np.where(np.abs(angles) < 0.6, distance, np.inf)
    return Scan(-math.pi, 2 * math.pi / 180, ranges, 12.0)


def drive(ex: Executor, pose, scan=FREE, seconds=60.0, dt=0.1, moves=True):
    """Integrate the executor's commands (odometry = truth here); returns the commands and the final pose."""
    pose = np.array(pose, float)
    t, cmds = 0.0, []
    while t < seconds and ex.status == "running":
        cmd = ex.step(t, Pose2D(*pose), pose, scan)
        cmds.append(cmd)
        if moves:
            pose = pose + [cmd.v * dt * math.cos(pose[2]), cmd.v * dt * math.sin(pose[2]), cmd.w * dt]
        t += dt
    return cmds, pose


def test_rotations_are_closed_on_odometry():
    ex = Executor()
    ex.set_plan([Rotate(math.radians(67.5), 0.0, 1.57)])
    _, pose = drive(ex, (0, 0, 0))
    assert ex.status == "done" and pose[2] == pytest.approx(math.radians(67.5), abs=0.03)


def test_a_drive_to_reaches_its_goal_and_heading():
    ex = Executor()
    ex.set_plan([DriveTo(((3.0, 1.0),), math.pi / 2, "B", "NORTH")])
    _, pose = drive(ex, (0, 0, 0))
    assert ex.status == "done"
    assert math.hypot(pose[0] - 3.0, pose[1] - 1.0) <= ExecutorConfig().goal_tolerance_m + 0.02
    assert abs(pose[2] - math.pi / 2) < 0.06


def test_a_blocked_drive_backs_off_tries_again_and_then_fails():
    cfg = ExecutorConfig(max_replans=2, stall_timeout_s=3.0)
    ex = Executor(cfg)
    ex.set_plan([DriveTo(((5.0, 0.0),), 0.0, "B", "NORTH")])
    cmds, _ = drive(ex, (0, 0, 0), scan=wall_ahead(0.3), seconds=120.0, moves=False)
    backs = [i for i, c in enumerate(cmds) if c.v < 0]
    assert backs, "never backed off"
    episodes = 1 + sum(1 for a, b in zip(backs, backs[1:], strict=False) if b != a + 1)
    assert episodes == cfg.max_replans and ex.status == "failed"
    assert any("backing off" in e for _, e in ex.events) and any("goal failed" in e for _, e in ex.events)


def test_a_forward_drive_stops_short_of_a_wall():
    ex = Executor()
    ex.set_plan([DriveForward(5.0, explore=False)])
    cmds, _ = drive(ex, (0, 0, 0), scan=wall_ahead(0.4))
    assert ex.status == "done" and all(c.v == 0 for c in cmds)


def test_nav2_mode_sends_goals_and_backs_off_through_behaviours():
    ex = Executor(ExecutorConfig(motion="nav2", max_replans=1))
    ex.set_plan([DriveTo(((5.0, 0.0),), 0.0, "B", "NORTH"), Wait(0.5)])
    first = ex.step(0.0, Pose2D(0, 0, 0), np.zeros(3), FREE)
    assert first.goal == NavGoal(5.0, 0.0, 0.0) and first.v == first.w == 0
    assert ex.step(0.1, Pose2D(0, 0, 0), np.zeros(3), FREE).goal is None  # sent once
    ex.remote_result(False)  # Nav2 aborted
    cancel = ex.step(0.2, Pose2D(0, 0, 0), np.zeros(3), FREE)
    backup = ex.step(0.3, Pose2D(0, 0, 0), np.zeros(3), FREE)
    assert cancel.cancel and backup.behaviour is not None and backup.behaviour.name == "backup"
    ex.remote_result(True)
    ex.step(0.4, Pose2D(0, 0, 0), np.zeros(3), FREE)
    again = ex.step(0.5, Pose2D(0, 0, 0), np.zeros(3), FREE)
    assert again.goal == NavGoal(5.0, 0.0, 0.0)
    ex.remote_result(True)
    ex.step(0.6, Pose2D(0, 0, 0), np.zeros(3), FREE)
    assert ex.status == "running" and isinstance(ex.current, Wait | type(None))


def test_a_new_plan_cancels_a_running_nav2_goal():
    ex = Executor(ExecutorConfig(motion="nav2"))
    ex.set_plan([DriveTo(((5.0, 0.0),), 0.0, "B", "NORTH")])
    ex.step(0.0, Pose2D(0, 0, 0), np.zeros(3), FREE)
    assert ex.set_plan([]) is True
    assert ex.step(0.1, Pose2D(0, 0, 0), np.zeros(3), FREE).cancel


def post_scan(pose, post, radius: float) -> Scan:
    """The lidar's view of one round post (map frame) from ``pose``, nothing else in range."""
    angles = -math.pi + 2 * math.pi / 360 * np.arange(360)
    dx, dy = post[0] - pose[0], post[1] - pose[1]
    c, s = np.cos(angles + pose[2]), np.sin(angles + pose[2])
    along = dx * c + dy * s
    miss = (dx * s - dy * c) ** 2
    hit = (along > 0) & (miss <= radius**2)
    ranges = np.where(hit, along - np.sqrt(np.maximum(radius**2 - miss, 0.0)), np.inf)
    return Scan(-math.pi, 2 * math.pi / 360, ranges, 12.0)


def drive_past(ex: Executor, post, radius: float, seconds: float = 90.0, dt: float = 0.1):
    """Like drive(), with the scan of a post following the robot; also the nearest the robot came to it."""
    pose, t, nearest = np.zeros(3), 0.0, math.inf
    while t < seconds and ex.status == "running":
        cmd = ex.step(t, Pose2D(*pose), pose, post_scan(pose, post, radius))
        pose = pose + [cmd.v * dt * math.cos(pose[2]), cmd.v * dt * math.sin(pose[2]), cmd.w * dt]
        nearest = min(nearest, math.hypot(pose[0] - post[0], pose[1] - post[1]) - radius)
        t += dt
    return pose, nearest, t


def test_a_drive_around_passes_a_post_that_ends_a_plain_drive():
    """A post 2 m ahead in the lane: the plain relative drive stops short of it, the drive around (the local
    planner's gap seeking, on odometry) reaches the point 4 m ahead without touching it."""
    plain = Executor()
    plain.set_plan([DriveForward(4.0, explore=False)])
    pose, _, _ = drive_past(plain, (2.0, 0.05), 0.15)
    assert plain.status == "done" and pose[0] < 2.0 - 0.15 - ExecutorConfig().stop_clearance_m + 0.05
    around = Executor()
    around.set_plan([DriveForward(4.0, explore=False, around=True)])
    pose, nearest, _ = drive_past(around, (2.0, 0.05), 0.15)
    assert around.status == "done", around.events
    assert math.hypot(pose[0] - 4.0, pose[1]) <= ExecutorConfig().goal_tolerance_m + 0.02
    assert nearest > ExecutorConfig().robot_radius_m


def test_a_drive_around_a_block_it_cannot_pass_fails_like_a_goal_within_its_time():
    """A wall across the lane: the drive around backs off, tries again and fails (the navigator then chooses
    with drives around barred), in less time than a map goal of the same length would take to time out."""
    cfg = ExecutorConfig(max_replans=2, stall_timeout_s=3.0)
    ex = Executor(cfg)
    ex.set_plan([DriveForward(5.0, explore=False, around=True)])
    cmds, _ = drive(ex, (0, 0, 0), scan=wall_ahead(0.3), seconds=200.0, moves=False)
    assert ex.status == "failed" and any("backing off" in e for _, e in ex.events)
    assert len(cmds) * 0.1 < 2.0 * 5.0 / cfg.cruise_speed_m_s + 15.0 + 1.0
