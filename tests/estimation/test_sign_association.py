"""Estimator.sign_probabilities: which map sign a sighting is, for every estimator."""

import numpy as np
import pytest
from helpers import robot_at_approach, run

from qrnav_prob.estimation import ESTIMATOR_NAMES, Pose2D, Sighting, make_estimator
from qrnav_prob.headings import Heading


def keyed(model, probabilities):
    return {model.signs[k].key: p for k, p in probabilities.items()}


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_a_tracked_robot_knows_the_sign_it_reads(diem, name):
    est = make_estimator(name, diem, np.random.default_rng(1))
    x, y = diem.approach_point("C", Heading.NORTH)
    est.set_pose(Pose2D(x, y, 0.0), np.diag([0.1, 0.1, 0.05]))
    robot = robot_at_approach(diem, est.sensor, "C", Heading.NORTH, seed=3)
    zs = list(robot.look(1))
    run([est], zs)
    a = est.sign_probabilities(zs[-1])
    assert keyed(diem, a.at_node)["C/DOWN"] >= 0.97
    assert a.at_node.keys() <= a.probability.keys()
    assert all(a.at_node[k] <= a.probability[k] + 1e-12 for k in a.at_node)


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_after_a_put_down_a_repeated_payload_is_ambiguous(diem, name):
    """STRAIGHTON from C's DOWN side looks the same as from D's, E's and F's: no sign is sure."""
    est = make_estimator(name, diem, np.random.default_rng(1))
    est.reset_global()
    robot = robot_at_approach(diem, est.sensor, "C", Heading.NORTH, seed=3)
    zs = list(robot.look(1))
    run([est], zs)
    p = keyed(diem, est.sign_probabilities(zs[-1]).probability)
    assert {"C/DOWN", "D/DOWN", "E/DOWN", "F/DOWN"} <= p.keys()
    assert max(p.values()) < 0.7 and sum(p.values()) <= 1.0 + 1e-9


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_after_a_put_down_the_stop_signs_of_one_node_add_up(diem, name):
    """Facing one of G's three STOP signs: which one is open, that it is one of G's is not.

    One sighting is not enough from a global belief (a 2% misread could have
    come from anywhere); a few more while the robot turns a little are.
    """
    est = make_estimator(name, diem, np.random.default_rng(1))
    est.reset_global()
    robot = robot_at_approach(diem, est.sensor, "G", Heading.NORTH, seed=3)
    zs = list(robot.look(1))
    run([est], zs)
    assert sum(est.sign_probabilities(zs[-1]).probability.values()) < 0.97
    for yaw in (0.15, -0.15, 0.15, -0.15, 0.0):
        run([est], robot.turn_to(yaw))
    zs = list(robot.look(1))
    run([est], zs)
    p = keyed(diem, est.sign_probabilities(zs[-1]).probability)
    assert p.keys() <= {"G/DOWN", "G/UP", "G/DX"} and sum(p.values()) >= 0.97
    assert max(p.values()) < 0.8


def test_garbage_unknown_and_lifted_associate_with_nothing(diem):
    est = make_estimator("pf", diem, np.random.default_rng(1))
    for payload in ("NOSIGNAL", "hello", "TURNAROUND"):
        assert est.sign_probabilities(Sighting(payload, 2.0, 0.0, 0.02, 0.01)).probability == {}
    est.kidnapped()
    assert est.sign_probabilities(Sighting("STOP", 2.0, 0.0, 0.02, 0.01)).probability == {}


@pytest.mark.parametrize("name", ["pf", "exact"])
def test_read_at_its_node_only_counts_within_the_node_radius(grid3, name):
    """at_node: the share of a sign's probability from poses within its node's radius (a sign read from afar
    is sure of the sign, not of being at the node: the navigator drives up before acting on the node)."""
    sign = next(s for s in grid3.signs if s.key == "E/S")
    centre = np.array(grid3.nodes["E"].centre)
    normal = np.array([np.cos(sign.yaw), np.sin(sign.yaw)])
    for distance, near in ((3.2, False), (1.0, True)):  # node radius 1.8 m: from the sign, along its normal
        x, y = np.array([sign.x, sign.y]) + distance * normal
        assert (np.hypot(x - centre[0], y - centre[1]) <= grid3.node_radius_m) == near
        est = make_estimator(name, grid3, np.random.default_rng(4))
        pose = np.array([[x, y, sign.yaw + np.pi]])
        est.set_pose(Pose2D(*pose[0]), np.diag([0.02**2, 0.02**2, 0.01**2]))
        r, b, rel, vis = est.sensor.expected(pose, np.array([est.sensor.sign_index(sign)]))
        assert vis[0, 0]
        z = Sighting(sign.payload, float(r[0, 0]), float(b[0, 0]), 0.03, 0.01, float(rel[0, 0]), 0.05,
                     yaw_ambiguous=False)
        a = est.sign_probabilities(z)
        p, at = keyed(grid3, a.probability)["E/S"], keyed(grid3, a.at_node).get("E/S", 0.0)
        assert p >= 0.9, (distance, p)
        assert (at >= 0.9 * p) if near else (at <= 0.05), (distance, p, at)
