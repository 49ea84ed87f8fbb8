import math

import numpy as np
import pytest
from helpers import robot_at_approach, run, true_state

from qrnav_prob.estimation import OdometryIncrement, Pose2D, make_estimator
from qrnav_prob.estimation.base import EstimatorConfig
from qrnav_prob.estimation.motion import sample_motion
from qrnav_prob.headings import Heading


@pytest.fixture(scope="module")
def exact(grid3):
    return make_estimator("exact", grid3, np.random.default_rng(0))


def test_global_belief_is_uniform_over_free_space_and_headings(exact, grid3):
    exact.reset_global()
    d = exact.belief().distribution
    assert d.sum() == pytest.approx(1.0)
    # every heading carries a quarter of the mass under a uniform prior
    assert np.allclose(d.reshape(-1, 4).sum(0), 0.25, atol=0.01)
    assert exact.belief().global_uncertainty


def test_motion_moves_the_mean_by_the_odometry(exact):
    exact.set_pose(Pose2D(10.0, 4.0, math.pi / 2), np.diag([0.01, 0.01, 0.001]))
    m0 = exact.belief().mean
    t = 0.0
    for k in range(20):  # 2 m north in 0.1 m steps
        before, after = Pose2D(0, 0.1 * k, math.pi / 2), Pose2D(0, 0.1 * (k + 1), math.pi / 2)
        exact.predict(OdometryIncrement(before, after, t, t + 0.5))
        t += 0.5
    exact._flush_motion()
    m1 = exact.belief().mean
    assert m1[1] - m0[1] == pytest.approx(2.0, abs=0.06)
    assert m1[0] == pytest.approx(m0[0], abs=0.06) and m1[2] == pytest.approx(math.pi / 2, abs=0.05)


def test_sightings_localise(exact, grid3):
    exact.reset_global()
    robot = robot_at_approach(grid3, exact.sensor, "F", Heading.NORTH, seed=3)
    run([exact], robot.look(1))
    run([exact], robot.drive_to(20.0, 10.0))
    run([exact], robot.drive_to(12.5, 10.0))  # F's world approaches the cross E, I's world the T at H
    truth = true_state(grid3, robot.pose)
    assert truth == ("E", Heading.WEST)
    # nothing seen on the way tells the two worlds apart: an exact tie, which the argmax must not be asked to break
    d = exact.belief().distribution
    p_truth, p_twin = d[grid3.state_number("E", Heading.WEST)], d[grid3.state_number("H", Heading.WEST)]
    assert p_truth == pytest.approx(0.5, abs=0.02) and p_truth + p_twin >= 0.99
    poses, w = exact.weighted_poses()
    mine = grid3.state_index(poses[:, 0], poses[:, 1], poses[:, 2]) == grid3.state_number("E", Heading.WEST)
    mean_xy = (w[mine, None] * poses[mine, :2]).sum(0) / w[mine].sum()
    assert np.hypot(*(mean_xy - robot.pose[:2])) < 0.2


def test_motion_spreads_the_belief_as_the_sampled_odometry_does(grid3):
    """The grid's motion noise (a blur along and across each heading slice's step, and in heading) against the
    odometry model the particle filter samples, on the same 4 m drive from the same Gaussian: along-track,
    cross-track and heading spreads within 20% at 148 heading bins. The error left is the heading resolution:
    the blur in heading comes in steps of half a bin, so the 76-bin default grows the cross-track spread from
    the heading's random walk too late (about half the sampled spread here); 148 bins halve the step."""
    s0 = np.array([0.05, 0.05, 0.03])
    start = Pose2D(10.0, 2.0, math.pi / 2)
    rng = np.random.default_rng(0)
    n = 100_000
    p = np.column_stack([rng.normal(10.0, s0[0], n), rng.normal(2.0, s0[1], n), rng.normal(math.pi / 2, s0[2], n)])
    cfg = EstimatorConfig(operator_pose_doubt=0.0)  # all the mass on the Gaussian, none anywhere
    for _ in range(40):
        p = sample_motion(p, 0.0, 0.1, 0.0, cfg.motion, rng)
    sampled = np.var(p, 0)
    spreads = {}
    for bins in (76, 148):
        est = make_estimator("exact", grid3, np.random.default_rng(1), cfg, heading_bins=bins)
        est.set_pose(start, np.diag(s0**2))
        t = 0.0
        for k in range(40):  # 4 m north in 0.1 m steps, as the robot's odometry reports them
            est.predict(OdometryIncrement(Pose2D(0, 0.1 * k, math.pi / 2), Pose2D(0, 0.1 * (k + 1), math.pi / 2),
                                          t, t + 0.3))
            t += 0.3
        est._flush_motion()
        spreads[bins] = np.diag(est.belief().covariance)
    np.testing.assert_allclose(spreads[148], sampled, rtol=0.2)
    # converging: the finer heading grid is nearer the sampled model on every axis
    assert (np.abs(spreads[148] - sampled) <= np.abs(spreads[76] - sampled) + 1e-4).all(), (spreads, sampled)
