import math

import numpy as np
import pytest

from qrnav_prob.errors import InputError
from qrnav_prob.estimation import OdometryIncrement, Pose2D, Sighting


def test_deltas_of_a_pure_translation_and_turn():
    inc = OdometryIncrement(Pose2D(0, 0, 0), Pose2D(0.1, 0.1, math.pi / 2), 0.0, 1.0)
    rot1, trans, rot2 = inc.deltas()
    assert rot1 == pytest.approx(math.pi / 4)
    assert trans == pytest.approx(math.hypot(0.1, 0.1))
    assert rot2 == pytest.approx(math.pi / 4)


def test_backwards_driving_keeps_rotation_small():
    rot1, trans, rot2 = OdometryIncrement(Pose2D(0, 0, 0), Pose2D(-0.1, 0, 0), 0.0, 1.0).deltas()
    assert trans == pytest.approx(-0.1) and rot1 == pytest.approx(0.0) and rot2 == pytest.approx(0.0)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_pose_refused(bad):
    with pytest.raises(InputError, match="not a finite number"):
        Pose2D(bad, 0.0, 0.0)


def test_time_backwards_and_absurd_jump_refused():
    with pytest.raises(InputError, match="time goes backwards"):
        OdometryIncrement(Pose2D(0, 0, 0), Pose2D(0.01, 0, 0), 5.0, 4.0)
    with pytest.raises(InputError, match="absurd increment"):
        OdometryIncrement(Pose2D(0, 0, 0), Pose2D(30.0, 0, 0), 0.0, 0.05)


@pytest.mark.parametrize("field, value, msg", [
    ("range_m", float("nan"), "finite"), ("range_m", -1.0, "outside"), ("range_m", 500.0, "outside"),
    ("bearing_rad", 4.0, "outside"), ("range_sigma_m", 0.0, "outside"), ("sign_yaw_rad", float("inf"), "finite"),
    # what the models can take (hostile input: sigmas of 1e300 overflowed every estimator, 1e-300 broke gtsam)
    ("range_sigma_m", 1e300, "outside"), ("bearing_sigma_rad", 1e-300, "outside"), ("range_m", 1e-300, "outside"),
    ("sign_yaw_sigma_rad", 50.0, "outside"), ("sign_yaw_rad", 7.0, "outside"),
    ("yaw_ambiguous", "yes", "true or false"),
])
def test_bad_sightings_refused(field, value, msg):
    kw = dict(payload="LEFT", range_m=1.0, bearing_rad=0.0, range_sigma_m=0.02, bearing_sigma_rad=0.01)
    kw[field] = value
    with pytest.raises(InputError, match=msg):
        Sighting(**kw)


@pytest.mark.parametrize("name", ["pf", "fg", "exact"])
def test_every_estimators_belief_is_strict_json(grid3, name):
    """The exact filter has no sample size (it was "ess": Infinity, which strict JSON parsers refuse)."""
    import json

    from qrnav_prob.estimation import make_estimator

    d = make_estimator(name, grid3, np.random.default_rng(0)).belief().as_dict()
    assert json.loads(json.dumps(d, allow_nan=False)) == d


def test_a_scans_points_are_its_returns_at_their_own_beam_angles():
    """The beam directions are shared between scans of the same layout (cached); each scan's points are still
    its ranges at those angles, and one scan cannot change another's."""
    from qrnav_prob.angles import wrap
    from qrnav_prob.records import Scan

    rng = np.random.default_rng(0)
    for beams, start, step in ((180, -math.pi, 2 * math.pi / 180), (7, 0.3, 0.11), (180, -math.pi, 2 * math.pi / 180)):
        ranges = rng.uniform(0.1, 14.0, beams)
        ranges[rng.random(beams) < 0.2] = np.inf
        ranges[rng.random(beams) < 0.1] = np.nan
        scan = Scan(start, step, ranges, 12.0)
        angles = wrap(start + step * np.arange(beams))
        ok = np.isfinite(scan.ranges) & (scan.ranges < 12.0)
        px, py = scan.points
        assert np.array_equal(scan._angles, angles)
        assert np.array_equal(px, scan.ranges[ok] * np.cos(angles[ok]))
        assert np.array_equal(py, scan.ranges[ok] * np.sin(angles[ok]))
        with pytest.raises(ValueError):
            scan._angles[0] = 1.0  # (shared: read-only)
