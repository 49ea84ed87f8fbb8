"""What every estimator shares (``estimation/base.py``): the update gates."""

import math

import numpy as np
import pytest

from qrnav_prob.estimation import OdometryIncrement, Pose2D, Sighting, SightingOutcome, make_estimator
from qrnav_prob.headings import Heading


@pytest.mark.parametrize("kind", ["pf", "exact", "fg"])
def test_a_sign_is_fused_again_only_after_the_robot_has_moved_or_turned_enough(diem, kind):
    """The frames of one sign from about one viewpoint are one reading: fused once per sighting_min_d of travel or
    sighting_min_a of turn (0.25 m, 0.2 rad), whatever the odometry's own update gate (0.1 m)."""
    est = make_estimator(kind, diem, np.random.default_rng(3))
    x, y = diem.approach_point("C", Heading.NORTH)
    est.set_pose(Pose2D(x, y, 0.0), np.diag([0.01, 0.01, 0.001]))
    sign = next(s for s in diem.signs if s.key == "C/DOWN")
    z = Sighting(sign.payload, 2.0, 0.1, 0.05, 0.02)
    odom, t = [0.0, 0.0, 0.0], 0.0

    def move(d=0.0, turn=0.0):
        nonlocal t
        new = [odom[0] + d, odom[1], odom[2] + turn]
        est.predict(OdometryIncrement(Pose2D(*odom), Pose2D(*new), t, t + 1.0))
        odom[:], t = new, t + 1.0

    assert est.update(z) == SightingOutcome.USED
    move(0.15)  # past the odometry's gate, not the sightings'
    assert est.update(z) == SightingOutcome.REPEATED
    move(0.15)
    assert est.update(z) == SightingOutcome.USED
    move(turn=0.15)
    assert est.update(z) == SightingOutcome.REPEATED
    move(turn=0.1)
    assert est.update(z) == SightingOutcome.USED


def _numpy_pose_stats(poses, w):
    """The numpy rows ``kernels.state_pose_moments`` replaced: the circular mean, then the weighted
    deviations [x - mx, y - my, wrap(yaw - mean yaw)] times their transpose."""
    from qrnav_prob.angles import wrap

    ww = w / w.sum()
    x, y, t = poses.T
    myaw = math.atan2(float(ww @ np.sin(t)), float(ww @ np.cos(t)))
    d = np.array([x - ww @ x, y - ww @ y, wrap(t - myaw)])
    return np.array([ww @ x, ww @ y, myaw]), (d * ww) @ d.T


@pytest.mark.parametrize("yaw", [0.3, 3.1], ids=["inside", "across pi"])
def test_weighted_pose_stats_are_the_numpy_rows(yaw):
    """The compiled moments agree with the numpy rows to rounding (their sums are reassociated, the yaw's sines
    are float32), across the wrap at pi too."""
    from qrnav_prob.angles import wrap
    from qrnav_prob.estimation.base import weighted_pose_stats

    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.normal(2.0, 0.3, 3000), rng.normal(-1.0, 0.2, 3000), rng.normal(yaw, 0.1, 3000)])
    poses[:, 2] = wrap(poses[:, 2])
    w = rng.random(3000)
    mean, cov = weighted_pose_stats(poses, w)
    want_mean, want_cov = _numpy_pose_stats(poses, w)
    assert np.allclose(mean[:2], want_mean[:2], rtol=0, atol=1e-12) and abs(wrap(mean[2] - want_mean[2])) < 1e-6
    assert np.allclose(cov, want_cov, rtol=1e-5, atol=1e-12)
    assert abs(mean[2]) > 3.0 if yaw > 3 else abs(mean[2] - 0.3) < 0.01


def test_state_pose_moments_take_only_the_state_asked_for():
    """A belief's estimate is its best state's poses alone: the moments of a state are the numpy rows of that
    state's poses (and their count), whatever the other states' poses and weights are."""
    from qrnav_prob import kernels

    rng = np.random.default_rng(5)
    n = 2001  # (an odd length: the vectorised loops' remainder too)
    poses = np.asfortranarray(np.column_stack([rng.normal(0, 3, n), rng.normal(0, 3, n), rng.uniform(-3, 3, n)]))
    states = rng.integers(0, 5, n)
    w = rng.random(n)
    for state in range(5):
        mine = states == state
        mean, cov, count = kernels.state_pose_moments(poses[:, 0], poses[:, 1], poses[:, 2], w, states, state)
        want_mean, want_cov = _numpy_pose_stats(poses[mine], w[mine])
        assert count == mine.sum()
        assert np.allclose(mean, want_mean, rtol=0, atol=1e-6) and np.allclose(cov, want_cov, rtol=1e-5, atol=1e-9)


def test_state_masses_are_bincounts_of_the_state_index():
    """The one-pass states and masses are ``state_index`` and ``np.bincount`` of it, bit for bit (poses off the
    map's free space in no state)."""
    from qrnav_prob.mapfile import load_map

    model = load_map("diem")
    rng = np.random.default_rng(6)
    x0, y0, x1, y1 = model.free.x_min, model.free.y_min, model.free.x_max, model.free.y_max
    n = 5000
    x, y, yaw = rng.uniform(x0, x1, n), rng.uniform(y0, y1, n), rng.uniform(-4, 4, n)
    w = rng.random(n)
    states, mass = model.state_masses(x, y, yaw, w)
    want = model.state_index(x, y, yaw)
    assert np.array_equal(states, want) and (want < 0).any() and (want >= 0).any()
    assert np.array_equal(mass, np.bincount(want[want >= 0], weights=w[want >= 0], minlength=model.n_states))
