"""What every estimator shares (``estimation/base.py``): the update gates."""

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
