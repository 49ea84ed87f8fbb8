"""Scripted sequences shared by the estimator tests."""

from __future__ import annotations

import numpy as np

from qrnav_prob.estimation import Sighting
from qrnav_prob.headings import Heading
from sim.scripted import ScriptedRobot


def total_variation(a, b) -> float:
    return 0.5 * float(np.abs(a.belief().distribution - b.belief().distribution).sum())


def true_state(model, pose):
    return model.state_name(int(model.state_index(*np.asarray(pose)[:, None])[0]))


def robot_at_approach(model, sensor, node, heading: Heading, seed: int) -> ScriptedRobot:
    x, y = model.approach_point(node, heading)
    return ScriptedRobot((x, y, model.heading_yaw(heading)), model, np.random.default_rng(seed))


def drive_from_a_to_b_on_diem(diem, est):
    """From a global belief: look at A's UP sign, drive into hall A, then on towards B. Returns the robot."""
    robot = robot_at_approach(diem, est.sensor, "A", Heading.SOUTH, seed=11)
    run([est], robot.look(2))
    yield robot
    run([est], robot.drive_to(-23.75, 0.35))  # into hall A
    run([est], robot.drive_to(-23.75, -6.5))  # heading EAST towards B
    yield robot


def drive_e_north_on_grid3(grid3, est) -> None:
    """A short seeded drive on GRID3 (look at E's sign, drive north-east): the reproducibility tests' sequence."""
    robot = robot_at_approach(grid3, est.sensor, "E", Heading.NORTH, seed=55)
    run([est], robot.look(1))
    run([est], robot.drive_to(10.0, 12.0))


def assert_localised(model, est, robot, p_min: float, tol_m: float) -> None:
    """The belief names the robot's true (node, heading), sure and converged, its mean within tol_m."""
    b = est.belief()
    truth = true_state(model, robot.pose)
    assert (b.node, b.heading) == (truth[0], truth[1].name), (b.node, b.heading, truth)
    assert b.probability >= p_min and b.converged
    assert np.hypot(*(b.mean[:2] - robot.pose[:2])) < tol_m


def run(estimators, events, on_sighting=None) -> int:
    n = 0
    for ev in events:
        for est in estimators:
            est.update(ev) if isinstance(ev, Sighting) else est.predict(ev)
        if isinstance(ev, Sighting):
            n += 1
            if on_sighting:
                on_sighting()
    return n
