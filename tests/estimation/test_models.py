"""The sighting model's sensor proposal: the poses a sighting implies must include where the robot is."""

import math

import numpy as np
import pytest

from qrnav_prob.estimation import Sighting, make_estimator
from qrnav_prob.estimation.likelihood import SightingModel
from qrnav_prob.mapfile import parse_map
from qrnav_prob.payload import parse_payload


@pytest.mark.parametrize("bearing_deg", [-25.0, 0.0, 20.0])
def test_the_sensor_proposal_puts_the_robot_where_it_is(diem, bearing_deg):
    """Off-axis signs (bearing != 0) too: a sign error in psi once put proposals 2 x bearing off."""
    sensor = SightingModel(diem)
    sign = next(s for s in diem.signs if s.key == "C/DOWN")
    k = sensor.sign_index(sign)
    # a robot 2 m in front of the sign, turned so that the sign is at the bearing asked for
    psi = sign.yaw + math.radians(10.0)
    x, y = sign.x + 2.0 * math.cos(psi), sign.y + 2.0 * math.sin(psi)
    yaw = psi + math.pi - math.radians(bearing_deg)
    pose = np.array([[x, y, yaw]])
    r, b, rel, vis = sensor.expected(pose, np.array([k]))
    assert vis[0, 0] and abs(math.degrees(b[0, 0]) - bearing_deg) < 1e-6
    z = Sighting(sign.payload, float(r[0, 0]), float(b[0, 0]), 0.01, 0.002, float(rel[0, 0]), 0.01,
                 yaw_ambiguous=False)
    draws = sensor.sample_poses(z, np.array([k]), 200, np.random.default_rng(0))
    assert (np.arange(200) % 2 == 1).any()  # (a decided yaw may be the wrong flip: every other draw takes it)
    flipped = draws[1::2]
    draws = draws[0::2]  # the draws of the yaw as read
    assert np.median(np.hypot(flipped[:, 0] - x, flipped[:, 1] - y)) > 0.3 or abs(rel[0, 0]) < 0.05
    err = np.hypot(draws[:, 0] - x, draws[:, 1] - y)
    yaw_err = np.abs((draws[:, 2] - yaw + math.pi) % (2 * math.pi) - math.pi)
    # spread by the model's sign-yaw floor (12 deg at 2 m: ~0.4 m); a 2 x bearing error is 40-50 deg and 1.5 m
    assert np.median(err) < 0.6 and np.median(yaw_err) < math.radians(15.0)
    # and the density the importance weights divide by is highest there
    q_true = sensor.proposal_density(pose, z, np.array([k]))[0]
    assert q_true >= np.percentile(sensor.proposal_density(draws, z, np.array([k])), 50)


@pytest.mark.parametrize("name", ["pf", "fg"])
def test_one_off_axis_sighting_from_a_global_belief_holds_the_truth(diem, name):
    """Put down anywhere, one sighting of a sign 25 degrees off the camera axis: the true state gets its share."""
    sign = next(s for s in diem.signs if s.key == "C/DOWN")
    psi = sign.yaw + math.radians(10.0)
    x, y = sign.x + 2.0 * math.cos(psi), sign.y + 2.0 * math.sin(psi)
    pose = np.array([[x, y, psi + math.pi - math.radians(25.0)]])
    est = make_estimator(name, diem, np.random.default_rng(3))
    idx = est.sensor.matching(parse_payload(sign.payload).command, None)
    r, b, rel, _ = est.sensor.expected(pose, np.array([est.sensor.sign_index(sign)]))
    est.update(Sighting(sign.payload, float(r[0, 0]), float(b[0, 0]), 0.02, 0.005, float(rel[0, 0]), 0.1))
    truth = int(diem.state_index(pose[:, 0], pose[:, 1], pose[:, 2])[0])
    # four signs say STRAIGHTON, each with two planar-flip yaws: the truth holds a share of that order
    assert est.belief().distribution[truth] > 0.5 / (2 * len(idx))


def _reference_likelihood(sensor: SightingModel, poses, z, idx):
    """The sighting model written out plainly from ``expected`` (angles wrapped explicitly, float64)."""
    from qrnav_prob.angles import wrap

    r, b, rel, vis = sensor.expected(poses, idx)
    sr, sb, sy = sensor.sigmas(z)
    g = np.exp(-0.5 * (((r - z.range_m) / sr) ** 2 + (wrap(b - z.bearing_rad) / sb) ** 2)) / (2 * math.pi * sr * sb)
    if z.sign_yaw_rad is not None:
        yaw = np.exp(-0.5 * (wrap(rel - z.sign_yaw_rad) / sy) ** 2)
        flip = 0.5 if z.yaw_ambiguous else sensor.cfg.sign_yaw_flip_probability  # the other planar solution
        yaw = (1 - flip) * yaw + flip * np.exp(-0.5 * (wrap(rel - z.flipped_yaw_rad) / sy) ** 2)
        g = g * yaw / (math.sqrt(2 * math.pi) * sy)
    return sensor.floor(z) + np.where(vis, g, 0.0).sum(1)


@pytest.mark.parametrize("yaw_mode", ["ambiguous", "signed", "none"])
def test_the_fast_likelihood_is_the_model_written_out(diem, yaw_mode):
    """The vectorised hot path (gates in the robot frame, float32 geometry) equals the plain formula."""
    sensor = SightingModel(diem)
    rng = np.random.default_rng(4)
    idx = sensor.matching(parse_payload("STRAIGHTON").command, None)
    sign = sensor.signs[idx[0]]
    # poses around one sign (many in view, some not, some behind walls) and all over the map
    near = np.column_stack([sign.x + rng.uniform(-4, 4, 3000), sign.y + rng.uniform(-4, 4, 3000),
                            rng.uniform(-math.pi, math.pi, 3000)])
    anywhere = np.column_stack([diem.free.sample(3000, rng), rng.uniform(-math.pi, math.pi, 3000)])
    yaw = {"ambiguous": (0.3, True), "signed": (-0.2, False), "none": (None, False)}[yaw_mode]
    z = Sighting("STRAIGHTON", 1.7, 0.25, 0.03, 0.01, yaw[0], 0.05, yaw_ambiguous=yaw[1])
    implied = sensor.sample_poses(z, idx, 3000, rng)  # where the sighting says the robot is (some behind walls)
    poses = np.concatenate([near, anywhere, implied])
    expected = _reference_likelihood(sensor, poses, z, idx)
    got = sensor.likelihood(poses, z, idx)
    assert (expected > sensor.floor(z) * 2).sum() > 500  # the case is not trivial: many poses see a sign
    np.testing.assert_allclose(got, expected, rtol=2e-4, atol=sensor.floor(z) * 1e-4)


def test_twin_signs_get_congruent_proposal_draws_that_move_alike(grid3):
    """Common random numbers: a stratum's draws sit alike relative to each twin sign, and share motion noise."""
    from qrnav_prob.estimation.motion import MotionModelConfig, sample_motion

    sensor = SightingModel(grid3)
    a, b = (next(s for s in grid3.signs if s.key == key) for key in ("A/N", "B/N"))
    z = Sighting(a.payload, 2.0, 0.05, 0.02, 0.005, 0.1, 0.1, yaw_ambiguous=False)
    idx = np.array([sensor.sign_index(a), sensor.sign_index(b)])
    draws = sensor.sample_poses(z, idx, 4000, np.random.default_rng(3))
    strata = sensor.proposal_strata(4000, idx)
    on_a, on_b = draws[0::4], draws[1::4]  # rows g, g + 4, ...: (sign, flip) groups a+, b+, a-, b-
    assert (strata[0::4] == strata[1::4]).all()
    offset = np.array([b.x - a.x, b.y - a.y])
    assert a.yaw == b.yaw and np.abs(on_b[:, :2] - on_a[:, :2] - offset).max() < 1e-9
    moved = sample_motion(draws, 0.3, 1.0, -0.2, MotionModelConfig(), np.random.default_rng(4), strata)
    assert np.abs(moved[1::4, :2] - moved[0::4, :2] - offset).max() < 1e-6
    assert np.std(moved[0::4, 0] - draws[0::4, 0]) > 0.005  # noise there is, just common


def test_the_one_sign_every_pose_fast_path_is_the_model_too(diem):
    """One candidate sign seen from every pose (the filter tracking in front of a sign): the compiled gates
    return one pair per pose, in order, and the fused likelihood is still floor + the pair's term."""
    sensor = SightingModel(diem)
    sign = next(s for s in diem.signs if s.key == "C/DOWN")
    k = np.array([sensor.sign_index(sign)])
    rng = np.random.default_rng(8)
    psi = sign.yaw + rng.uniform(-0.3, 0.3, 500)
    dist = rng.uniform(1.5, 2.5, 500)
    poses = np.column_stack([sign.x + dist * np.cos(psi), sign.y + dist * np.sin(psi),
                             psi + math.pi + rng.uniform(-0.2, 0.2, 500)])
    poses = poses[sensor.expected(poses, k)[3][:, 0]]
    assert len(poses) > 300
    z = Sighting(sign.payload, 2.0, 0.05, 0.03, 0.01, 0.1, 0.05, yaw_ambiguous=False)
    x, y, t = (poses[:, i].astype(np.float32) for i in range(3))
    g = sensor.visibility.gated_pairs(x, y, t, k)
    assert np.array_equal(g.rows, np.arange(len(poses))) and (g.kj == 0).all()  # the case this test is about
    np.testing.assert_allclose(sensor.likelihood(poses, z, k), _reference_likelihood(sensor, poses, z, k), rtol=2e-4,
                               atol=sensor.floor(z) * 1e-4)


def test_a_wall_between_the_camera_and_a_sign_hides_it_in_the_model_itself(corridor_data):
    """The filters' own sighting model (the simulator has its own): from a parallel corridor behind 0.8 m of wall,
    3.5 m from B's sign and within its readable angle, a sighting that fits range and bearing exactly is
    explained no better than the floor; the same from a pose in the sign's own corridor is."""
    data = corridor_data
    data["corridors"].append({"name": "parallel", "polygon": [[-2.2, 2.0], [22.2, 2.0], [22.2, 4.4], [-2.2, 4.4]]})
    model = parse_map(data, "corridor with a parallel corridor behind a wall (test map)")
    sensor = SightingModel(model)
    sign = next(s for s in model.signs if s.key == "B/N")
    k = np.array([sensor.sign_index(sign)])
    for (x, y), behind_a_wall in (((12.4, 2.4), True), ((13.3, 0.9), False)):
        assert model.free.contains(np.array([x]), np.array([y]))[0]
        dx, dy = x - sign.x, y - sign.y
        assert math.hypot(dx, dy) < 4.0 and abs(math.atan2(dy, dx) - sign.yaw) < math.radians(65)
        pose = np.array([[x, y, math.atan2(-dy, -dx)]])  # facing the sign: bearing 0
        z = Sighting(sign.payload, math.hypot(dx, dy), 0.0, 0.03, 0.01, None, 0.05)
        lik = sensor.likelihood(pose, z, k)[0]
        if behind_a_wall:
            assert lik == pytest.approx(sensor.floor(z), rel=1e-6)
        else:
            assert lik > 100 * sensor.floor(z)


def test_a_signs_placement_error_is_range_noise_and_bearing_noise_that_grows_as_the_sign_comes_closer(diem):
    """The map places a printed sign to within sign_position_sigma_m: a reading's range sigma holds that, and its
    bearing sigma that over the range, so that a near reading does not claim a bearing the map cannot give."""
    from qrnav_prob.estimation.likelihood import SightingModelConfig

    exact, placed = (SightingModel(diem, SightingModelConfig(sign_position_sigma_m=s)) for s in (0.0, 0.05))
    for r in (0.5, 1.0, 3.0):
        z = Sighting("STRAIGHTON", r, 0.1, 0.02, 0.005, 0.0, 0.05)
        (sr0, sb0, sy0), (sr, sb, sy) = exact.sigmas(z), placed.sigmas(z)
        assert math.isclose(sr**2 - sr0**2, 0.05**2, rel_tol=1e-9)
        assert math.isclose(sb**2 - sb0**2, (0.05 / r) ** 2, rel_tol=1e-9)
        assert sy == sy0
    far, near = (placed.sigmas(Sighting("STRAIGHTON", r, 0.1, 0.02, 0.005, 0.0, 0.05))[1] for r in (3.0, 0.5))
    assert near > 1.5 * far


def reference_near(sign_xy32, x, y, idx, reach):
    """Visibility.near as numpy computed it before the kernel."""
    sx, sy = sign_xy32[idx, 0], sign_xy32[idx, 1]
    gap_x = np.maximum(np.maximum(x.min() - sx, sx - x.max()), 0.0)
    gap_y = np.maximum(np.maximum(y.min() - sy, sy - y.max()), 0.0)
    return np.nonzero(gap_x * gap_x + gap_y * gap_y <= reach**2)[0]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_signs_near_a_cloud_are_the_numpy_bounding_box_test(any_map, dtype):
    """The compiled box test picks the same signs as the numpy one, at the reach's edge, and none for a NaN."""
    vis, rng = SightingModel(any_map).visibility, np.random.default_rng(3)
    idx = np.arange(len(any_map.signs))
    picked = set()
    for _ in range(300):
        centre = vis.sign_xy[rng.integers(len(idx))] + rng.normal(0, 4.0, 2)
        pts = (centre + rng.normal(0, rng.uniform(0.01, 2.0), (int(rng.integers(1, 400)), 2))).astype(dtype)
        x, y, sub = pts[:, 0], pts[:, 1], np.sort(rng.choice(idx, int(rng.integers(1, len(idx) + 1)), False))
        for reach in (rng.uniform(0.5, 8.0), 5.0):
            got = vis.near(x, y, sub, reach)
            assert np.array_equal(got, reference_near(vis._sign_xy32, x, y, sub, reach))
            picked.add(0 < len(got) < len(sub))
    assert picked == {True, False}  # some clouds had only part of the signs near
    x[0] = np.nan
    assert len(vis.near(x, y, idx, 5.0)) == 0 == len(reference_near(vis._sign_xy32, x, y, idx, 5.0))
