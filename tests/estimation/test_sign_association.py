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
