import math

import numpy as np
import pytest

from qrnav_prob.bench.perception import SIGN_SIZE_M, bench_world
from qrnav_prob.estimation.likelihood import SightingModel
from qrnav_prob.perception.decode import SignReader
from qrnav_prob.perception.geometry import NoiseModel, geometry_from_corners, sighting_from_corners
from qrnav_prob.perception.render import CameraRenderer, degradation_for
from qrnav_prob.profiles.camera import CameraIntrinsics, load_camera_profile

OAKD_RGB = CameraIntrinsics(640, 480, 69.0)  # the 640x480 stream these tests were written for


@pytest.mark.parametrize("distance, yaw_deg, offset_deg", [(0.8, 0, 0), (1.5, 20, 10), (2.2, 10, -15)])
def test_range_and_bearing_from_rendered_corners(distance, yaw_deg, offset_deg):
    world = bench_world("RIGHT")
    psi = math.radians(yaw_deg)
    cam = np.array([0.9 - distance * math.cos(psi), -distance * math.sin(psi)])
    look = math.atan2(-cam[1], 0.9 - cam[0]) + math.radians(offset_deg)
    frame = CameraRenderer(world, OAKD_RGB).render((cam[0], cam[1], look))
    det = SignReader().decode(frame)[0]
    g = geometry_from_corners(det.corners, OAKD_RGB, SIGN_SIZE_M)
    truth_r, truth_b, truth_yaw, _ = SightingModel(world).expected(np.array([[cam[0], cam[1], look]]), np.array([0]))
    assert g.range_m == pytest.approx(truth_r[0, 0], rel=0.02)
    assert math.degrees(abs(g.bearing_rad - truth_b[0, 0])) < 0.5
    # the sign yaw is either right or its planar flip; a decided one within 15 deg, one flagged ambiguous (nearly
    # head-on, where the two planar solutions meet) within 30 (measured: 0.0, 0.6 decided; 25.8 ambiguous at 2.2 m)
    errs = [abs(g.sign_yaw_rad - truth_yaw[0, 0]), abs(g.sign_yaw_rad + truth_yaw[0, 0])]
    assert min(errs) < math.radians(30 if g.yaw_ambiguous else 15), [math.degrees(e) for e in errs]
    assert g.yaw_ambiguous or errs[0] < math.radians(15)  # decided: the right solution, not the flip


def test_degenerate_corners_give_nothing():
    assert geometry_from_corners(np.zeros((4, 2)), OAKD_RGB, 0.2) is None
    assert geometry_from_corners(np.full((4, 2), np.nan), OAKD_RGB, 0.2) is None
    assert sighting_from_corners("LEFT", np.zeros((4, 2)), OAKD_RGB, 0.2) is None



def _cv2_sd_per_px(obj, rvec, tvec, k: CameraIntrinsics) -> np.ndarray:
    """The sigmas through OpenCV's own Jacobian (d pixels / d (Rodrigues vector, t)) and Rodrigues' Jacobian of
    the rotation, as ``geometry`` computed them before ``kernels.pose_noise_per_px``."""
    import cv2

    rot, d_rot = cv2.Rodrigues(rvec)
    j = cv2.projectPoints(obj, rvec, tvec, k.matrix, None)[1][:, :6]
    cov = np.linalg.inv(j.T @ j)
    f0, f2 = rot[0, 2], rot[2, 2]
    tx, tz = tvec[0], tvec[2]
    r2 = tx * tx + tz * tz
    grads = np.zeros((3, 6))
    grads[0, 3], grads[0, 5] = tx / math.sqrt(r2), tz / math.sqrt(r2)
    grads[1, 3], grads[1, 5] = -tz / r2, tx / r2
    grads[2, :3] = (f0 * d_rot[:, 8] - f2 * d_rot[:, 2]) / (f0 * f0 + f2 * f2)
    return np.sqrt(np.einsum("ij,jk,ik->i", grads, cov, grads)), rot


def test_pose_noise_per_px_is_opencvs_jacobian_in_another_parametrisation():
    """The compiled sensitivities (the rotation perturbed on the right) are the quadratic forms of OpenCV's
    Rodrigues-vector Jacobian to rounding, over random views of a 20 cm code from 0.5-6 m; a view J^T J does not
    constrain (all four corners at one point) gives finite, capped sigmas through the pseudo-inverse."""
    from qrnav_prob import kernels
    from qrnav_prob.perception.geometry import MAX_SIGMA_RAD, _sd_per_px

    rng = np.random.default_rng(3)
    h = 0.1
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], float)
    for _ in range(300):
        rvec = rng.normal(0, 0.6, 3)
        tvec = np.array([rng.normal(0, 0.5), rng.normal(0, 0.2), rng.uniform(0.5, 6.0)])
        want, rot = _cv2_sd_per_px(obj, rvec, tvec, OAKD_RGB)
        ok, sd, _, _ = kernels.pose_noise_per_px(obj, rot, tvec, float(OAKD_RGB.fx))
        assert ok and np.allclose(sd, want, rtol=1e-9, atol=0)
    ok, _, _, _ = kernels.pose_noise_per_px(np.zeros((4, 3)), np.eye(3), np.array([0.0, 0.0, 2.0]), 500.0)
    sd = _sd_per_px(np.zeros((4, 3)), np.eye(3), np.array([0.0, 0.0, 2.0]), OAKD_RGB)
    assert not ok and all(math.isfinite(v) for v in sd) and sd[1] <= MAX_SIGMA_RAD and sd[2] <= MAX_SIGMA_RAD


def test_a_small_far_code_reports_the_yaw_it_cannot_resolve():
    """A sign read head-on from 3 m in a 640x480 frame: its yaw changes the code's outline by a fraction of a
    pixel (foreshortening is flat at 0), and the sighting says so; from 0.8 m the yaw is a measurement."""
    vga = CameraIntrinsics(640, 480, 66.0)
    world = bench_world("GOBACK")
    spreads = {}
    for distance in (0.8, 3.0):
        frame = CameraRenderer(world, vga).render((0.9 - distance, 0.0, 0.0))
        det = next(d for d in SignReader().decode(frame) if d.text == "GOBACK")
        z = sighting_from_corners(det.text, det.corners, vga, SIGN_SIZE_M)
        spreads[distance] = (math.degrees(z.sign_yaw_sigma_rad), z.range_sigma_m)
    assert spreads[3.0][0] > 15.0 and spreads[0.8][0] < 6.0, spreads
    assert spreads[3.0][1] > 2 * spreads[0.8][1], spreads


def test_the_reported_spread_covers_degraded_frames_of_a_far_oblique_sign():
    """The trial that went wrong (vga, rendered camera): readings of a sign 24 degrees off its normal came out
    near 0 with the profile's 1.6 degree spread, and the filter believed them. On the profile's degraded frames
    from 2.2 m (12 and 24 degrees off, the look +-10 degrees), each reading's yaw is within 3 of its own reported
    sigmas (measured: at most 2.2 sigma; the profile's spread alone leaves errors of 8-20 deg at 5-12 of it)."""
    profile = load_camera_profile("vga")
    world = bench_world("GOBACK")
    renderer, degradation = CameraRenderer.for_profile(world, profile), degradation_for(profile)
    noise = NoiseModel.for_profile("vga")
    ratios = []
    for yaw_deg in (12, 24):
        for seed in range(12):
            rng = np.random.default_rng(seed)
            psi = math.radians(yaw_deg)
            cam = (0.9 - 2.2 * math.cos(psi), -2.2 * math.sin(psi))
            look = math.atan2(-cam[1], 0.9 - cam[0]) + math.radians(rng.uniform(-10, 10))
            found = [d for d in SignReader().decode(renderer.render((*cam, look), rng, degradation))
                     if d.text == "GOBACK"]
            if not found:
                continue
            z = sighting_from_corners("GOBACK", found[0].corners, profile.intrinsics, SIGN_SIZE_M, noise)
            _, _, truth, _ = SightingModel(world).expected(np.array([[*cam, look]]), np.array([0]))
            error = min(abs(z.sign_yaw_rad - truth[0, 0]), abs(z.flipped_yaw_rad - truth[0, 0]))  # the flip is weighed
            ratios.append(error / z.sign_yaw_sigma_rad)
    assert len(ratios) >= 16
    assert np.mean(np.array(ratios) <= 3.0) >= 0.95, np.round(ratios, 2)


@pytest.mark.parametrize("distance, yaw_deg, look_off_deg", [(3.0, 30, 20), (3.0, -20, -25), (2.0, 50, 10)])
def test_the_other_planar_solution_is_the_reflection_about_the_line_of_sight(distance, yaw_deg, look_off_deg):
    """IPPE's two solutions for a sign off the optical axis: the second is the first reflected about the line of
    sight (Sighting.flipped_yaw_rad, 2 bearing - yaw), not minus it: a sign 20 deg off to the side that faces the
    camera 30 deg askew flips to 10 deg, and the estimators weighed -30."""
    import cv2

    from qrnav_prob.perception.geometry import _yaw_of

    world = bench_world("GOBACK")
    renderer = CameraRenderer(world, OAKD_RGB)
    psi = math.radians(yaw_deg)
    cam = (0.9 - distance * math.cos(psi), -distance * math.sin(psi))
    look = math.atan2(-cam[1], 0.9 - cam[0]) + math.radians(look_off_deg)
    corners, _ = renderer.project((*cam, look), renderer.sign_corners_3d(world.signs[0]))
    z = sighting_from_corners("GOBACK", corners, OAKD_RGB, SIGN_SIZE_M)
    h = SIGN_SIZE_M / 2
    square = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], np.float64)
    _, rvecs, _, errs = cv2.solvePnPGeneric(square, corners, OAKD_RGB.matrix, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    yaws = [_yaw_of(cv2.Rodrigues(r)[0]) for r in np.array(rvecs)[np.argsort(np.ravel(errs))]]
    assert abs(yaws[0] - z.sign_yaw_rad) < 1e-9
    assert abs(math.degrees(yaws[1] - z.flipped_yaw_rad)) < 1.0
    assert abs(math.degrees(yaws[1] + z.sign_yaw_rad)) > 10.0  # the old model's flip is not it


def test_a_decided_flip_is_the_right_solution_on_degraded_far_frames():
    """A reading says its yaw flip is decided only when the two planar solutions' reprojection errors differ by
    more than the corners' noise could: on tb4-720p's degraded frames 1.5-4.5 m from a sign 10-45 deg off its
    normal, the ratio test alone let about a fifth of "decided" flips be the wrong one (the estimators weigh a
    decided flip as wrong 5% of the time; a rendered DIEM trial went to the twin the wrong flips pointed at)."""
    profile = load_camera_profile("tb4-720p")
    world = bench_world("LEFT")
    renderer, degradation = CameraRenderer.for_profile(world, profile), degradation_for(profile)
    rng = np.random.default_rng(3)
    decided = wrong = 0
    for distance in (1.5, 2.5, 3.5, 4.5):
        for yaw_deg in (10, 20, 30, 45):
            for k in range(4):
                psi = math.radians(yaw_deg) * (1 if k % 2 else -1)
                cam = (0.9 - distance * math.cos(psi), -distance * math.sin(psi))
                look = math.atan2(-cam[1], 0.9 - cam[0]) + math.radians(rng.uniform(-15, 15))
                found = [d for d in SignReader().decode(renderer.render((*cam, look), rng, degradation))
                         if d.text == "LEFT"]
                if not found:
                    continue
                z = sighting_from_corners("LEFT", found[0].corners, profile.intrinsics, SIGN_SIZE_M)
                if z.yaw_ambiguous:
                    continue
                _, _, truth, _ = SightingModel(world).expected(np.array([[*cam, look]]), np.array([0]))
                decided += 1
                wrong += abs(z.flipped_yaw_rad - truth[0, 0]) < abs(z.sign_yaw_rad - truth[0, 0])
    assert decided >= 3 and wrong == 0, (decided, wrong)


def test_square_poses_are_opencvs_ippe_square():
    """The compiled IPPE (``kernels.square_poses``) gives OpenCV's SOLVEPNP_IPPE_SQUARE poses and reprojection
    errors to rounding (OpenCV's own rotation-vector round trip: 1e-7) over random views of codes 10-30 cm from
    0.4-8 m, turned either way, with 0-3 px of corner noise; the readings' geometry keeps OpenCV's choice of the
    best solution, its flip verdict and its area test (cv2.contourArea)."""
    import cv2

    from qrnav_prob import kernels
    from qrnav_prob.perception.geometry import AMBIGUITY_RATIO, FLIP_MARGIN_PX, _quad_area

    k = CameraIntrinsics(1280, 720, 66.0)
    rng = np.random.default_rng(5)
    for i in range(2000):
        h = rng.uniform(0.05, 0.15)
        obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], float)
        facing = math.pi if i % 2 else 0.0  # (rotation vectors near pi: OpenCV's round trip is at its worst)
        turn = np.array([rng.uniform(-0.3, 0.3), facing + rng.uniform(-1.4, 1.4), rng.uniform(-0.2, 0.2)])
        rot = cv2.Rodrigues(turn)[0]
        t = np.array([rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(0.4, 8.0)])
        cam = obj @ rot.T + t
        px = cam[:, :2] / cam[:, 2:] * k.fx + k.matrix[:2, 2] + rng.normal(0, rng.choice([0, 0.3, 1, 3]), (4, 2))
        _, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, px, k.matrix, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        ok, rots, ts, errs2 = kernels.square_poses(px, k.fx, k.width / 2, k.height / 2, h)
        assert ok and len(tvecs) == 2
        want = np.argsort(np.ravel(errs))
        got = np.argsort(errs2)
        for a, b in zip(want, got, strict=True):
            assert np.abs(cv2.Rodrigues(rvecs[a])[0] - rots[b]).max() < 1e-6
            assert np.abs(tvecs[a].ravel() - ts[b]).max() < 1e-9 * np.linalg.norm(t)
            assert abs(float(errs[a][0]) - errs2[b]) < 1e-5
        g = geometry_from_corners(px, k, 2 * h)
        e = np.sort(np.ravel(errs))
        assert g.yaw_ambiguous == bool(e[1] < AMBIGUITY_RATIO * max(e[0], 1e-3) or e[1] - e[0] < FLIP_MARGIN_PX)
        assert _quad_area(px) == cv2.contourArea(px.astype(np.float32))
    ok, _, _, _ = kernels.square_poses(np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]]), 500.0, 320.0,
                                       240.0, 0.1)
    assert not ok  # collinear corners: no homography
