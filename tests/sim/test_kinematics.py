import math

import numpy as np
import pytest

from qrnav_prob.angles import wrap
from qrnav_prob.profiles.odometry import OdometryProfile, load_odometry_profile
from sim.kinematics import WheelOdometry, unicycle_step


def test_straight_line_and_arc_exact():
    assert np.allclose(unicycle_step(np.array([1.0, 2.0, 0.0]), 0.3, 0.0, 2.0), [1.6, 2.0, 0.0])
    # a quarter circle of radius 1 m
    p = unicycle_step(np.array([0.0, 0.0, 0.0]), 1.0, 1.0, math.pi / 2)
    assert np.allclose(p, [1.0, 1.0, math.pi / 2])


def test_angle_wrapping():
    assert wrap(3 * math.pi) == pytest.approx(-math.pi)
    assert wrap(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert np.allclose(wrap(np.array([3 * math.pi, -3 * math.pi / 2])), [-math.pi, math.pi / 2])
    p = unicycle_step(np.array([0.0, 0.0, 3.1]), 0.0, 1.0, 0.1)
    assert -math.pi <= p[2] < math.pi


def test_noise_free_odometry_reproduces_the_motion():
    odo = WheelOdometry(OdometryProfile(drift=0.0), np.random.default_rng(0))
    a, b = np.array([5.0, 5.0, 1.0]), unicycle_step(np.array([5.0, 5.0, 1.0]), 0.3, 0.2, 1.0)
    o0, o1 = odo.measure(a, b)
    assert np.hypot(*(o1[:2] - o0[:2])) == pytest.approx(np.hypot(*(b[:2] - a[:2])))
    assert wrap(o1[2] - o0[2]) == pytest.approx(wrap(b[2] - a[2]))


def _distance_error(profile, rng, metres: float, step: float = 0.03) -> float:
    """Odometry distance minus true distance after driving straight ``metres`` in steps of ``step``."""
    odo = WheelOdometry(profile, rng)
    pose = np.zeros(3)
    start = odo.pose.copy()
    for _ in range(int(round(metres / step))):
        new = pose + [step, 0.0, 0.0]
        odo.measure(pose, new)
        pose = new
    return float(np.hypot(*(odo.pose[:2] - start[:2])) - metres)


@pytest.mark.parametrize("name, drift", [("drift-5pct", 0.05), ("drift-10pct", 0.10)])
def test_odometry_drifts_as_its_profile_says_and_mostly_systematically(name, drift):
    """1-sigma distance error after 1 m ~ drift (Create 3 users: ~10 cm on 1 m); after 2 m it has doubled, as a
    per-run scale error does (a zero-mean error per step would average out to ~sqrt(2) of it)."""
    profile = load_odometry_profile(name)
    assert profile.drift == drift
    one = [_distance_error(profile, np.random.default_rng(s), 1.0) for s in range(400)]
    two = [_distance_error(profile, np.random.default_rng(s), 2.0) for s in range(400)]
    assert np.std(one) == pytest.approx(drift, rel=0.15)
    assert np.std(two) / np.std(one) > 1.8  # sqrt(2) = 1.41 for an error that averages out
    assert abs(np.mean(one)) < 3 * drift / math.sqrt(400)


def test_a_drift_fraction_names_its_shipped_profile_or_makes_one():
    assert load_odometry_profile(0.05).name == "drift-5pct" and load_odometry_profile(0.1).name == "drift-10pct"
    other = load_odometry_profile(0.07)
    assert other.drift == 0.07 and other.scale_sigma == pytest.approx(0.07 * math.sqrt(0.75))
