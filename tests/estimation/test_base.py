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


@pytest.mark.parametrize("yaw", [0.3, 3.1], ids=["inside", "across pi"])
def test_weighted_pose_stats_are_the_numpy_rows_bit_for_bit(yaw):
    """The compiled deviations (``kernels.pose_deviations``) give the floats of the numpy rows they replaced:
    [x - mx, y - my, wrap(yaw - mean yaw)], weighted, times their transpose."""
    from qrnav_prob.angles import wrap
    from qrnav_prob.estimation.base import weighted_pose_stats

    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.normal(2.0, 0.3, 3000), rng.normal(-1.0, 0.2, 3000), rng.normal(yaw, 0.1, 3000)])
    poses[:, 2] = wrap(poses[:, 2])
    w = rng.random(3000)
    mean, cov = weighted_pose_stats(poses, w)
    ww = w / w.sum()
    x, y, t = poses.T
    t32 = t.astype(np.float32)
    myaw = math.atan2(float(ww @ np.sin(t32)), float(ww @ np.cos(t32)))
    d = np.array([x - ww @ x, y - ww @ y, wrap(t - myaw)])
    assert np.array_equal(mean, [ww @ x, ww @ y, myaw]) and np.array_equal(cov, (d * ww) @ d.T)
    assert abs(mean[2]) > 3.0 if yaw > 3 else abs(mean[2] - 0.3) < 0.01
