"""The simulated camera's view: the compiled kernel sees what the numpy geometry it replaced saw."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qrnav_prob.angles import wrap
from qrnav_prob.perception.render import SIGN_CENTRE_HEIGHT_M
from qrnav_prob.profiles.camera import load_camera_profile
from sim.camera import MAX_INCIDENCE_RAD, SignView


def reference_in_view(view: SignView, pose, discs, reach_m):
    """SignView.in_view as numpy computed it before the kernel."""
    x, y, yaw = pose
    d = view.xy - [x, y]
    r = np.hypot(d[:, 0], d[:, 1])
    cand = np.nonzero((r <= reach_m) & (r > 0.05))[0]
    if len(cand) == 0:
        return cand, *(np.zeros(0),) * 4
    los = np.arctan2(d[cand, 1], d[cand, 0])
    bearing = wrap(los - yaw)
    rel_yaw = wrap(view.yaw[cand] - yaw - math.pi)
    incidence = np.abs(wrap(view.yaw[cand] - (los + math.pi)))
    c, s = math.cos(yaw), math.sin(yaw)
    right = np.stack([-np.sin(view.yaw[cand]), np.cos(view.yaw[cand])], 1)
    ok = incidence < MAX_INCIDENCE_RAD
    for side in (-1.0, 1.0):
        edge = view.xy[cand] + side * view.half_sheet[cand, None] * right - [x, y]
        zc = edge[:, 0] * c + edge[:, 1] * s
        xc = -(edge[:, 1] * c - edge[:, 0] * s)
        for height in (SIGN_CENTRE_HEIGHT_M + view.half_sheet[cand], SIGN_CENTRE_HEIGHT_M - view.half_sheet[cand]):
            yc = -(height - view.cam_h)
            with np.errstate(divide="ignore", invalid="ignore"):
                u = view.w / 2 + view.fx * xc / zc
                v = view.h / 2 + view.fx * yc / zc
            ok &= (zc > 0.05) & (u >= 0) & (u <= view.w) & (v >= 0) & (v <= view.h)
    keep = [j for j in np.nonzero(ok)[0] if _line_of_sight(view, pose, int(cand[j]), discs)]
    keep = np.array(keep, np.int64)
    return cand[keep], r[cand][keep], bearing[keep], rel_yaw[keep], incidence[keep]


def _line_of_sight(view, pose, sign, discs):
    sx, sy = view.xy[sign]
    to_cam = np.array([pose[0] - sx, pose[1] - sy])
    dist = float(np.hypot(*to_cam))
    end = np.array([sx, sy]) + 0.05 * to_cam / max(dist, 1e-9)
    length = float(np.hypot(*(end - np.asarray(pose[:2]))))
    t = np.linspace(0.0, 1.0, max(int(np.ceil(length / 0.05)) + 1, 2))
    pts = np.asarray(pose[:2])[None, :] + (end - np.asarray(pose[:2]))[None, :] * t[:, None]
    if not view.map.free.contains(pts[:, 0], pts[:, 1]).all():
        return False
    for ox, oy, orad in discs:
        tt = ((ox - pose[0]) * (sx - pose[0]) + (oy - pose[1]) * (sy - pose[1])) / max(dist * dist, 1e-12)
        tt = min(max(tt, 0.0), 1.0)
        if math.hypot(pose[0] + tt * (sx - pose[0]) - ox, pose[1] + tt * (sy - pose[1]) - oy) < orad:
            return False
    return True


@pytest.mark.parametrize("profile", ["tb4-720p", "tb4-preview", "vga"])
def test_the_kernel_sees_what_the_numpy_geometry_saw(any_map, profile):
    view = SignView(any_map, load_camera_profile(profile))
    rng = np.random.default_rng(7)
    seen = 0
    for sign in any_map.signs[:12]:  # poses in front of signs (most see one), and random ones
        for _ in range(10):
            d = rng.uniform(0.3, 6.0)
            off = rng.normal(0, 0.5)
            pose = np.array([sign.x + d * math.cos(sign.yaw + off), sign.y + d * math.sin(sign.yaw + off),
                             sign.yaw + math.pi + rng.normal(0, 0.4)])
            discs = [(pose[0] + rng.normal(0, 1.5), pose[1] + rng.normal(0, 1.5), 0.25) for _ in range(2)]
            got = view.in_view(pose, discs, 7.0)
            want = reference_in_view(view, pose, discs, 7.0)
            assert np.array_equal(got[0], want[0])
            for a, b in zip(got[1:], want[1:], strict=True):
                assert np.allclose(a, b, rtol=0, atol=1e-12)
            seen += len(got[0])
    assert seen > 20  # the poses saw signs: the comparison compared something


def test_the_analytic_cameras_errors_grow_as_the_code_shrinks_and_its_reports_cover_them():
    """The world's analytic camera reads a code's projected corners with the fitted corner noise through the
    reader's pose solver: from 2.4 m its sign yaw errs about three times what it does from 0.8 m (a fixed spread per
    profile made far readings as good as near ones: the world was kinder than the rendered camera), and each
    reading's reported sigma covers its error as the reader's does."""
    from qrnav_prob.bench.perception import bench_world
    from qrnav_prob.estimation.likelihood import SightingModel
    from sim.camera import AnalyticCamera

    world = bench_world("GOBACK")
    camera = AnalyticCamera(world, load_camera_profile("vga"), certain=True)
    rng = np.random.default_rng(5)
    spread, covered = {}, []
    for distance in (0.8, 2.4):
        psi = math.radians(20.0)
        pose = np.array([0.9 - distance * math.cos(psi), -distance * math.sin(psi), 0.0])
        pose[2] = math.atan2(-pose[1], 0.9 - pose[0])
        _, _, truth, _ = SightingModel(world).expected(pose[None], np.array([0]))
        errors = []
        for _ in range(300):
            z = camera.read(pose, 0.0, (), rng, 0.0)[0].sighting
            error = min(abs(wrap(z.sign_yaw_rad - truth[0, 0])), abs(wrap(z.flipped_yaw_rad - truth[0, 0])))
            errors.append(error)
            covered.append(error <= 3 * z.sign_yaw_sigma_rad)
        spread[distance] = float(np.percentile(errors, 68.3))
    assert spread[2.4] > 2 * spread[0.8], spread  # (measured: 1.5 and 4.3 deg)
    assert np.mean(covered) >= 0.97
