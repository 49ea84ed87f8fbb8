"""Lidar scans as evidence: the likelihood field, its gating, and what it tells each estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qrnav_prob.errors import InputError
from qrnav_prob.estimation import EstimatorConfig, OdometryIncrement, Pose2D, Sighting, make_estimator
from qrnav_prob.estimation.motion import MotionModelConfig
from qrnav_prob.estimation.scan_model import ScanModel, ScanModelConfig
from qrnav_prob.records import Scan

BEAMS = np.linspace(-math.pi, math.pi, 180, endpoint=False)

# the corridor fixture (conftest.py): one corridor from x = -2.2 to 22.2, 2.4 m wide; GOBACK signs at x = 0.6 (A)
# and x = 10.6 (B), read from 2 m heading -x. From A's reading pose the corridor's end is 4.8 m ahead; from B's,
# 12.2 m ahead (beyond the lidar) and 9.6 m behind.
AT_A = (2.6, -0.6, math.pi)
AT_B = (12.6, -0.6, math.pi)


def scan_at(model, pose, rng=None, max_m: float = 12.0) -> Scan:
    """A scan of the map's own walls from ``pose`` (plus 1 cm of noise when rng is given)."""
    r = model.free.clearances(pose[0], pose[1], pose[2] + BEAMS, max_m)
    if rng is not None:
        r = r + rng.normal(0.0, 0.01, len(r))
    return Scan(float(BEAMS[0]), float(BEAMS[1] - BEAMS[0]), np.where(r >= max_m, np.inf, r), max_m)


def _goback() -> Sighting:
    return Sighting(payload="GOBACK", range_m=2.0, bearing_rad=0.0, range_sigma_m=0.03, bearing_sigma_rad=0.01,
                    sign_yaw_rad=0.0, sign_yaw_sigma_rad=0.03, yaw_ambiguous=False)


def _mass_near(est, x: float, radius: float = 1.5) -> float:
    poses, w = est.weighted_poses()
    return float(w[np.abs(poses[:, 0] - x) < radius].sum())


def test_a_scan_pins_the_pose_along_the_corridor_only_where_a_wall_ends_it(corridor):
    model = ScanModel(corridor.free, ScanModelConfig())
    near_end, middle = (20.5, 0.0, 0.0), (10.0, 0.0, 0.0)
    for pose, pinned in ((near_end, True), (middle, False)):
        scan = scan_at(corridor, pose, np.random.default_rng(1))
        poses = np.array([pose, (pose[0] - 0.4, pose[1], pose[2]), (pose[0], pose[1] + 0.4, pose[2])])
        ll = model.log_likelihood(poses, scan)
        assert ll[0] > ll[2] + 1.0  # across the corridor, always
        assert (ll[0] > ll[1] + 0.5) == pinned, (pose, ll)  # along it, only where the end wall is in reach


def test_a_scan_of_clutter_costs_at_most_the_floor_times_the_effective_beams(corridor):
    cfg = ScanModelConfig()
    model = ScanModel(corridor.free, cfg)
    clutter = Scan(0.0, 0.1, np.full(60, 0.8), 12.0)  # a ring of returns 0.8 m round the robot: nothing mapped
    ll = model.log_likelihood(np.array([[10.0, 0.0, 0.0]]), clutter)
    floor = cfg.effective_beams * math.log(cfg.clutter / (1.0 + cfg.clutter))
    assert floor - 1e-9 <= ll[0] < 0.5 * floor
    assert np.all(model.table <= 0.0) and math.isclose(float(model.table.min()), floor / cfg.effective_beams,
                                                        rel_tol=1e-5)


@pytest.mark.parametrize("kind", ["pf", "fg", "exact"])
def test_a_scan_tells_twin_signs_apart_where_the_walls_differ(corridor, kind):
    """Every estimator: GOBACK at 2 m is A's sign or B's; the scans of a 1 m drive on (the end wall 4.8 m
    ahead, then closer) say A. (A likelihood field weighs the returns only: that B would see a wall behind it
    that the scans do not show is no evidence to it, so each scan says little.)"""
    est = make_estimator(kind, corridor, np.random.default_rng(3))
    est.update(_goback())
    before = _mass_near(est, AT_B[0]) / _mass_near(est, AT_A[0])
    assert 0.5 < before < 2.0, before
    odo, rng = Pose2D(0.0, 0.0, 0.0), np.random.default_rng(4)
    for k in range(4):
        assert est.scan_update(scan_at(corridor, (AT_A[0] - 0.25 * k, AT_A[1], math.pi), rng))
        new = Pose2D(odo.x + 0.25, 0.0, 0.0)
        est.predict(OdometryIncrement(odo, new, 0.5 * k, 0.5 * k + 0.5))
        odo = new
    after = _mass_near(est, AT_B[0] - 1.0) / max(_mass_near(est, AT_A[0] - 1.0), 1e-12)
    assert after < 0.3 * before, (before, after)
    assert est.stats["scans"] == 4


def test_with_scans_a_wheel_scale_error_does_not_carry_the_particles_past_the_wall(corridor):
    """Odometry reads 15% short while the robot drives 6 m up to the corridor's end (the particles carry wheel
    scale errors of 10%, 1-sigma): without scans the cloud lags by most of the 0.9 m, with them it keeps up."""
    errors = {}
    for enabled in (False, True):
        cfg = EstimatorConfig(motion=MotionModelConfig(scale_sigma=0.1), scan=ScanModelConfig(enabled=enabled))
        est = make_estimator("pf", corridor, np.random.default_rng(7), cfg)
        truth = np.array([14.0, 0.0, 0.0])
        est.set_pose(Pose2D(*truth), np.diag([0.01, 0.01, 0.001]))
        odo, rng = Pose2D(0.0, 0.0, 0.0), np.random.default_rng(8)
        for k in range(60):
            truth[0] += 0.1
            new = Pose2D(odo.x + 0.085, 0.0, 0.0)
            est.predict(OdometryIncrement(odo, new, 0.5 * k, 0.5 * k + 0.5))
            odo = new
            est.scan_update(scan_at(corridor, truth, rng))
        poses, w = est.weighted_poses()
        errors[enabled] = abs(float(w @ poses[:, 0]) - truth[0])
        assert est.stats["scans"] == (20 if enabled else 0)  # once per 0.25 m of odometry (3 steps), the first at once
    assert errors[False] > 0.6 and errors[True] < 0.15, errors


def test_scans_are_fused_once_per_move_not_while_global_or_lifted_and_bad_ones_move_nothing(corridor):
    est = make_estimator("pf", corridor, np.random.default_rng(2))
    scan = scan_at(corridor, AT_A)
    assert not est.scan_update(scan)  # global: a corridor's scan fits all along it
    est.set_pose(Pose2D(*AT_A), np.diag([0.04, 0.04, 0.01]))
    assert est.scan_update(scan)
    assert not est.scan_update(scan)  # the robot has not moved: the same reading again
    est.predict(OdometryIncrement(Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 0.0, 1.1), 0.0, 0.5))  # turned 1.1 rad
    assert est.scan_update(scan)
    v = est.version
    est.predict(OdometryIncrement(Pose2D(0.0, 0.0, 1.1), Pose2D(0.0, 0.0, 0.0), 0.5, 1.0))
    assert not est.scan_update(Scan(0.0, 0.1, np.full(60, np.nan), 12.0))  # no return: nothing to weigh
    assert not est.scan_update(Scan(0.0, 0.1, np.full(60, np.inf), 12.0))
    est.kidnapped()
    assert not est.scan_update(scan)
    assert est.version == v + 2  # the motion applied by the first empty scan, and the lift
    with pytest.raises(InputError, match="scan"):
        est.scan_update([1.0, 2.0])
    assert est.stats["scans"] == 2
