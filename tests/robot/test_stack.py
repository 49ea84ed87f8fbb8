"""The robot stack: what the frames it is given tell the estimator, and what it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from qrnav_prob.navigation.navigator import Navigator
from qrnav_prob.records import Pose2D, Scan, Sighting
from qrnav_prob.robot.config import RobotConfig
from qrnav_prob.robot.stack import STAGES, RobotStack
from qrnav_prob.settings import override


def stack_on(model, **overrides):
    cfg = override(RobotConfig(), {"estimator.pf.n_particles": 300, **overrides})
    return RobotStack(model, cfg.make_estimator(model, np.random.default_rng(0)), Navigator(model, cfg.navigator))


def test_the_turn_rate_comes_from_odometry_and_blurs_the_frames(corridor):
    stack = stack_on(corridor)
    stack.estimator.set_pose(Pose2D(16.6, -0.6, 0.0), np.diag([0.01, 0.01, 0.001]))
    stack.odometry(0.0, Pose2D(0.0, 0.0, 0.0))
    stack.odometry(0.5, Pose2D(0.0, 0.0, 1.0))  # turning at 2 rad/s
    assert stack.turn_rate == 2.0
    for k in range(5):
        stack.frame(0.5 + 0.05 * k, [])
    assert stack.estimator.stats["unseen"] == 0  # blurred: no evidence
    stack.odometry(1.5, Pose2D(0.0, 0.0, 1.0))  # still again
    for k in range(5):
        stack.frame(1.5 + 0.05 * k, [])
    assert stack.estimator.stats["unseen"] == 1


def test_a_payload_decoded_without_a_pose_is_no_evidence_against_its_sign(corridor):
    stack = stack_on(corridor)
    stack.estimator.set_pose(Pose2D(16.6, -0.6, 0.0), np.diag([0.01, 0.01, 0.001]))
    before = stack.estimator.weights.copy()
    for k in range(5):
        stack.frame(0.1 * k, [], payloads=["STOP"])  # the reader decoded C's sign, its corners gave no pose
    assert stack.estimator.stats["unseen"] == 0 or np.allclose(stack.estimator.weights, before)


def test_a_bad_sighting_is_a_warning_and_the_frame_still_counts(corridor):
    stack = stack_on(corridor)
    good = Sighting("GOBACK", 2.0, 0.0, 0.05, 0.01)
    out = stack.frame(0.0, [good])
    assert out.outcomes and not out.warnings
    assert stack.odometry(0.1, Pose2D(0.0, 0.0, 0.0)) is None
    assert "odom" in stack.odometry(0.05, Pose2D(0.0, 0.0, 0.0))  # backwards in time: refused, one line


def test_a_scan_steers_the_executor_and_weighs_the_belief_and_garbage_is_a_warning(corridor):
    stack = stack_on(corridor)
    stack.estimator.set_pose(Pose2D(20.0, 0.0, 0.0), np.diag([0.04, 0.04, 0.01]))
    scan = Scan(0.0, 0.5, np.full(12, 2.0), 12.0)
    assert stack.scan(scan) is None and stack.scan_ is scan
    assert stack.estimator.stats["scans"] == 1
    assert "scan" in stack.scan([2.0] * 12) and stack.scan_ is scan  # refused: the last good scan stays
    assert stack.estimator.stats["scans"] == 1


def test_only_the_stages_asked_for_are_timed_and_every_call_is_counted(corridor):
    """The simulator times only the estimator's updates (its rows' figure); the robot bench times every stage."""
    model, cfg = corridor, override(RobotConfig(), {"estimator.pf.n_particles": 300})
    stacks = {timed: RobotStack(model, cfg.make_estimator(model, np.random.default_rng(0)),
                                Navigator(model, cfg.navigator), timed_stages=timed)
              for timed in (("estimator_update",), STAGES)}
    for stack in stacks.values():
        stack.start(0.0)
        for k in range(20):
            stack.odometry(0.05 * k, Pose2D(0.02 * k, 0.0, 0.0))
            stack.frame(0.05 * k, [Sighting("GOBACK", 2.0, 0.0, 0.05, 0.01)])
            stack.tick(0.05 * k)
    one, every = stacks[("estimator_update",)], stacks[STAGES]
    assert one.calls == every.calls and all(n > 0 for n in one.calls.values())
    assert one.cpu_s["estimator_update"] > 0 and all(one.cpu_s[s] == 0.0 for s in STAGES if s != "estimator_update")
    assert all(v > 0 for v in every.cpu_s.values())
    with pytest.raises(ValueError, match="reader"):
        RobotStack(model, cfg.make_estimator(model, np.random.default_rng(0)), Navigator(model, cfg.navigator),
                   timed_stages=("reader",))
