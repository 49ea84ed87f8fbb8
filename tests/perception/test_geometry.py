import math

import numpy as np
import pytest

from qrnav_prob.bench.perception import SIGN_SIZE_M, bench_world
from qrnav_prob.estimation.likelihood import SightingModel
from qrnav_prob.perception.decode import SignReader
from qrnav_prob.perception.geometry import geometry_from_corners, sighting_from_corners
from qrnav_prob.perception.render import CameraRenderer
from qrnav_prob.profiles.camera import CameraIntrinsics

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
