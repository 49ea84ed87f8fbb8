import math

import numpy as np
import pytest

from sim.kinematics import OdometryNoise, WheelOdometry, unicycle_step, wrap


def test_straight_line_and_arc_exact():
    assert np.allclose(unicycle_step(np.array([1.0, 2.0, 0.0]), 0.3, 0.0, 2.0), [1.6, 2.0, 0.0])
    # a quarter circle of radius 1 m
    p = unicycle_step(np.array([0.0, 0.0, 0.0]), 1.0, 1.0, math.pi / 2)
    assert np.allclose(p, [1.0, 1.0, math.pi / 2])


def test_angle_wrapping():
    assert wrap(3 * math.pi) == pytest.approx(-math.pi)
    assert wrap(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    p = unicycle_step(np.array([0.0, 0.0, 3.1]), 0.0, 1.0, 0.1)
    assert -math.pi <= p[2] < math.pi


def test_noise_free_odometry_reproduces_the_motion():
    odo = WheelOdometry(OdometryNoise(0, 0, 0), np.random.default_rng(0))
    a, b = np.array([5.0, 5.0, 1.0]), unicycle_step(np.array([5.0, 5.0, 1.0]), 0.3, 0.2, 1.0)
    o0, o1 = odo.measure(a, b)
    assert np.hypot(*(o1[:2] - o0[:2])) == pytest.approx(np.hypot(*(b[:2] - a[:2])))
    assert wrap(o1[2] - o0[2]) == pytest.approx(wrap(b[2] - a[2]))
