import math

import numpy as np
import pytest
from helpers import (
    assert_localised,
    drive_e_north_on_grid3,
    drive_from_a_to_b_on_diem,
    robot_at_approach,
    run,
    true_state,
)

from qrnav_prob.errors import ConfigError, InputError
from qrnav_prob.estimation import OdometryIncrement, Pose2D, Sighting, SightingOutcome, make_estimator
from qrnav_prob.estimation.factor_graph import adjoint_of_inverse, compose, increment_covariance
from qrnav_prob.estimation.motion import MotionModelConfig
from qrnav_prob.headings import Heading


def fg_for(model, seed=1, **kw):
    return make_estimator("fg", model, np.random.default_rng(seed), **kw)


def test_pose_algebra_matches_gtsam():
    import gtsam

    p, d = np.array([[1.0, -2.0, 0.7]]), np.array([0.4, 0.1, -0.3])
    expected = gtsam.Pose2(*p[0]).compose(gtsam.Pose2(*d))
    assert compose(p, d)[0] == pytest.approx([expected.x(), expected.y(), expected.theta()])
    assert adjoint_of_inverse(d) == pytest.approx(gtsam.Pose2(*d).inverse().AdjointMap())


def test_increment_covariance_matches_sampled_motion():
    """The first-order covariance of one odometry increment against Monte Carlo of the motion model."""
    from qrnav_prob.estimation.motion import sample_motion

    cfg = MotionModelConfig()
    rot1, trans, rot2 = 0.2, 0.5, -0.1
    d, cov = increment_covariance(rot1, trans, rot2, cfg)
    end = sample_motion(np.zeros((200000, 3)), rot1, trans, rot2, cfg, np.random.default_rng(0))
    c, s = math.cos(d[2]), math.sin(d[2])
    err = end - d
    local = np.stack([c * err[:, 0] + s * err[:, 1], -s * err[:, 0] + c * err[:, 1], err[:, 2]], 1)
    assert np.cov(local.T) == pytest.approx(cov, rel=0.05, abs=1e-5)  # first order: the cross terms differ


def test_tracks_a_drive_within_tolerance(any_map):
    fg = fg_for(any_map, seed=9)
    node, heading = any_map.arrival_states()[3]
    robot = robot_at_approach(any_map, fg.sensor, node, heading, seed=99)
    fg.set_pose(Pose2D(*robot.pose), np.diag([0.05, 0.05, 0.01]))
    errors = []
    run([fg], robot.drive_to(*any_map.nodes[node].centre), on_sighting=lambda: errors.append(
        np.hypot(*(fg.belief().mean[:2] - robot.pose[:2]))))
    assert errors and max(errors) < 0.15
    b = fg.belief()
    assert (b.node, b.heading) == tuple(v if isinstance(v, str) else v.name for v in true_state(any_map, robot.pose))


def test_converges_from_global_on_diem(diem):
    fg = fg_for(diem)
    assert fg.belief().global_uncertainty and not fg.hypotheses
    steps = drive_from_a_to_b_on_diem(diem, fg)
    next(steps)
    assert len(fg.hypotheses) >= 4  # every sign with that payload proposed a pose
    robot = next(steps)
    assert true_state(diem, robot.pose) == ("B", Heading.EAST)
    assert_localised(diem, fg, robot, p_min=0.97, tol_m=0.2)


def test_equally_consistent_associations_keep_two_hypotheses_until_evidence_separates(grid3):
    fg = fg_for(grid3, seed=2)
    robot = robot_at_approach(grid3, fg.sensor, "A", Heading.SOUTH, seed=102)
    run([fg], robot.look(1))
    run([fg], robot.drive_to(0.0, 0.0))
    # the corner A and the T-junction B look the same from here (the exact filter splits 50/50)
    d = fg.belief().distribution
    a, b = grid3.state_number("A", Heading.SOUTH), grid3.state_number("B", Heading.SOUTH)
    assert d[a] == pytest.approx(0.5, abs=0.1) and d[b] == pytest.approx(0.5, abs=0.1)
    weights = sorted(math.exp(h.log_weight) for h in fg.hypotheses)[-2:]
    assert weights[0] == pytest.approx(weights[1], rel=0.25)
    run([fg], robot.drive_to(3.0, 0.0))
    run([fg], robot.drive_to(8.6, 0.0))
    truth = true_state(grid3, robot.pose)
    bel = fg.belief()
    assert (bel.node, bel.heading) == (truth[0], truth[1].name) and bel.probability > 0.9


def test_put_down_then_sightings_recover_the_true_node(diem):
    fg = fg_for(diem, seed=3)
    x, y = diem.approach_point("A", Heading.SOUTH)
    fg.set_pose(Pose2D(x, y, diem.heading_yaw(Heading.SOUTH)), np.diag([0.01, 0.01, 0.001]))
    fg.kidnapped()
    fg.released()
    assert fg.belief().global_uncertainty and fg.belief().probability < 0.2
    node, heading = "G", Heading.WEST
    robot = robot_at_approach(diem, fg.sensor, node, heading, seed=13)
    run([fg], robot.look(1))
    run([fg], robot.turn_to(robot.pose[2] + 0.4))
    run([fg], robot.turn_to(robot.pose[2] - 0.8))
    run([fg], robot.drive_to(*diem.nodes[node].centre))
    b = fg.belief()  # at G's centre the heading is split (as the exact filter's); the node is not
    node_mass = b.distribution.reshape(-1, 4).sum(1)[diem.node_names.index(node)]
    assert b.node == node == true_state(diem, robot.pose)[0] and node_mass > 0.9


def test_unannounced_kidnap_reseeds_the_bank(diem):
    fg = fg_for(diem, seed=7)
    robot = robot_at_approach(diem, fg.sensor, "C", Heading.NORTH, seed=77)
    fg.set_pose(Pose2D(*robot.pose), np.diag([0.01, 0.01, 0.001]))
    run([fg], robot.look(3))
    gx, gy = diem.approach_point("G", Heading.WEST)
    robot.pose = np.array([gx, gy, diem.heading_yaw(Heading.WEST)])  # carried off, nobody says so
    for _ in range(3):
        run([fg], robot.turn_to(robot.pose[2] + 0.3))
        run([fg], robot.turn_to(robot.pose[2] - 0.3))
    run([fg], robot.drive_to(*diem.nodes["G"].centre))
    assert fg.recoveries >= 1 and fg.belief().node == "G"


def test_seeded_runs_are_identical(grid3):
    out = []
    for _ in range(2):
        fg = fg_for(grid3, seed=5)
        drive_e_north_on_grid3(grid3, fg)
        out.append((fg.poses.copy(), [h.log_weight for h in fg.hypotheses], fg.belief().distribution))
    assert np.array_equal(out[0][0], out[1][0]) and out[0][1] == out[1][1]
    assert np.array_equal(out[0][2], out[1][2])


def test_garbage_and_bad_records_never_move_the_belief(diem):
    fg = fg_for(diem)
    fg.set_pose(Pose2D(-10.0, 0.3, 0.0), np.diag([0.04, 0.04, 0.01]))
    before = fg.belief()
    for text in ("hello", "LEFT\x00", "Q9:STOP"):
        assert fg.update(Sighting(text, 1.0, 0.0, 0.02, 0.01)) in (SightingOutcome.NOT_A_SIGN,
                                                                   SightingOutcome.UNKNOWN_SIGN)
    with pytest.raises(InputError):
        fg.predict(OdometryIncrement(Pose2D(0, 0, 0), Pose2D(float("nan"), 0, 0), 0, 1))
    with pytest.raises(InputError):
        fg.set_pose(Pose2D(0, 0, 0), np.full((3, 3), np.nan))
    after = fg.belief()
    assert np.array_equal(before.mean, after.mean) and np.array_equal(before.distribution, after.distribution)


def test_walls_weigh_down_a_hypothesis_and_a_lost_bank_goes_global(diem):
    fg = fg_for(diem)
    fg.set_pose(Pose2D(-10.0, 0.3, math.pi / 2), np.diag([0.01, 0.01, 0.001]))  # facing a corridor wall
    pose = np.array([0.0, 0.0, 0.0])
    for k in range(30):  # odometry says it drove 3 m straight through the wall
        fg.predict(OdometryIncrement(Pose2D(*pose), Pose2D(pose[0] + 0.1, 0.0, 0.0), k, k + 1))
        pose[0] += 0.1
    assert fg.belief().global_uncertainty and not fg.hypotheses


def test_bad_config_is_refused(diem):
    with pytest.raises(ConfigError, match="max_hypotheses"):
        fg_for(diem, max_hypotheses=0)
    with pytest.raises(ConfigError, match="unknown estimator"):
        make_estimator("fgx", diem, np.random.default_rng(0))
