"""Range, bearing and sign yaw from a code's four corners (IPPE for a square, as OpenCV's IPPE_SQUARE).

A planar square seen from one view has two poses that reproject almost
equally well (the yaw flip). IPPE returns both; when their reprojection
errors are close we report the sign yaw as ambiguous instead of a wrong
certainty, and the estimators weigh both.

Each sighting reports its own noise: the corners' pixel noise propagated
through the pose (the reprojection Jacobian), so a small, far code reports
the yaw it barely resolves (a code 25 px wide seen 24 degrees off its
normal is foreshortened by 2 px) instead of the spread of a profile's
average frame; the profile's fitted spreads are floors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..errors import ConfigError
from ..profiles.camera import CameraIntrinsics
from ..profiles.detection import DetectionModel
from ..records import MAX_SIGHTING_RANGE_M, MIN_SIGHTING_RANGE_M, Sighting

AMBIGUITY_RATIO = 2.0  # second-best / best reprojection error below this: the yaw flip is undecided
# ... or second-best - best below this [px]: a gap the corners' noise makes. On tb4-720p's degraded frames (1.5-4.5
# m, 10-45 deg off the normal) the ratio alone let 12 of 68 "decided" flips be the wrong one; a gap of 1 px or
# more was never wrong (22 of 96 readings), 0.5-1 px wrong 3 of 16 times.
FLIP_MARGIN_PX = 1.0
CORNER_PX = 1.0  # corner noise [px]: 68th percentiles 0.55-0.9 on the profiles' degraded frames (tools/corner_noise.py)
MAX_SIGMA_RAD = math.pi  # a pose direction the corners do not constrain at all


@dataclass(frozen=True)
class NoiseModel:
    """1-sigma noise a sighting reports: by default a little wider than `qrnav bench perception --fit` measures
    on the shipped profiles (range 0.8-0.9%, bearing 0.03-0.07 deg, sign yaw 1.6-1.9 deg, 68th percentiles);
    ``for_profile`` takes a profile's own measurement."""

    range_fraction: float = 0.01
    bearing_rad: float = math.radians(0.3)
    sign_yaw_rad: float = math.radians(3.0)
    corner_px: float = CORNER_PX  # 1-sigma pixel noise of a detected corner, propagated through the pose

    @classmethod
    def measured(cls, range_fraction: float, bearing_rad: float, sign_yaw_rad: float) -> NoiseModel:
        """A fit's 68th percentiles, with floors (a fit on rendered frames is a little kinder than the world)."""
        return cls(max(range_fraction, 0.005), max(bearing_rad, math.radians(0.1)), max(sign_yaw_rad,
                                                                                         math.radians(1.5)))

    @classmethod
    def for_profile(cls, profile: str) -> NoiseModel:
        """The noise a sighting reports with this camera profile: its fitted detection model's spreads, the
        defaults where it has none."""
        try:
            m = DetectionModel.load(profile)
        except ConfigError:
            return cls()
        return cls.measured(m.range_fraction, m.bearing_rad, m.sign_yaw_rad)


@dataclass(frozen=True)
class SignGeometry:
    range_m: float  # in the ground plane, camera to code centre
    bearing_rad: float  # positive to the left
    sign_yaw_rad: float
    yaw_ambiguous: bool
    reprojection_px: float
    # 1-sigma errors per pixel of corner noise (multiply by the corners' noise in px), from the reprojection Jacobian
    range_m_per_px: float = 0.0
    bearing_rad_per_px: float = 0.0
    sign_yaw_rad_per_px: float = 0.0


def geometry_from_corners(corners: np.ndarray, intrinsics: CameraIntrinsics, size_m: float) -> SignGeometry | None:
    """Pose of a square code of side size_m from its TL, TR, BR, BL pixel corners; None if degenerate.

    Both IPPE poses by ``kernels.square_poses``: OpenCV's SOLVEPNP_IPPE_SQUARE, its reprojection errors to
    4e-7 px and its rotations to 4e-8, at a seventh of its cost (``tests/perception/test_geometry.py``)."""
    c = np.asarray(corners, np.float64).reshape(4, 2)
    if not np.all(np.isfinite(c)) or _quad_area(c) < 4.0:
        return None
    h = size_m / 2
    ok, rots, ts, errs = kernels.square_poses(c, float(intrinsics.fx), intrinsics.width / 2, intrinsics.height / 2, h)
    if not ok:
        return None
    best, other = (0, 1) if errs[0] <= errs[1] else (1, 0)
    t, rot = ts[best], rots[best]  # (the best solution's: its yaw and its noise read the same rotation)
    rng = math.hypot(t[0], t[2])
    bearing = math.atan2(-t[0], t[2])
    e_best, e_other = float(errs[best]), float(errs[other])
    ambiguous = e_other < AMBIGUITY_RATIO * max(e_best, 1e-3) or e_other - e_best < FLIP_MARGIN_PX
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], np.float64)
    per_px = _sd_per_px(obj, rot, t, intrinsics)
    return SignGeometry(rng, bearing, _yaw_of(rot), bool(ambiguous), e_best, *per_px)


def _quad_area(c: np.ndarray) -> float:
    """The quadrilateral's area as cv2.contourArea computes it (float32 corners, the shoelace from the last)."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = c.astype(np.float32).tolist()
    return 0.5 * abs((x3 * y0 - y3 * x0) + (x0 * y1 - y0 * x1) + (x1 * y2 - y1 * x2) + (x2 * y3 - y2 * x3))


def _sd_per_px(obj, rot, tvec, intrinsics: CameraIntrinsics) -> tuple[float, float, float]:
    """(range m, bearing rad, sign yaw rad) 1-sigma per pixel of isotropic corner noise: the pose covariance
    (J^T J)^-1 of the reprojection Jacobian J through the gradients of range, bearing and yaw
    (``kernels.pose_noise_per_px``)."""
    ok, sd, jtj, grads = kernels.pose_noise_per_px(obj, rot, tvec, float(intrinsics.fx))
    if not ok:  # a degenerate view: large, not infinite, spreads
        sd = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", grads, np.linalg.pinv(jtj), grads), 0.0))
    return min(float(sd[0]), 1e3), min(float(sd[1]), MAX_SIGMA_RAD), min(float(sd[2]), MAX_SIGMA_RAD)


def _yaw_of(R: np.ndarray) -> float:
    """The sign's facing direction under rotation R, relative to the reverse optical axis (0: looking straight
    back)."""
    f = R[:, 2]  # the object's z axis (x right, y up on the print) points out of the printed face
    alpha = math.atan2(-f[0], f[2])  # facing direction relative to the camera's heading (left positive)
    return (alpha - math.pi + math.pi) % (2 * math.pi) - math.pi


def sighting_from_corners(payload: str, corners: np.ndarray, intrinsics: CameraIntrinsics, size_m: float,
                          noise: NoiseModel = NoiseModel(), stamp: float = 0.0) -> Sighting | None:
    g = geometry_from_corners(corners, intrinsics, size_m)
    if g is None or not MIN_SIGHTING_RANGE_M <= g.range_m <= MAX_SIGHTING_RANGE_M:
        return None  # (four corners a pose fits only out of any reading's range: not a reading)
    px = noise.corner_px
    return Sighting(payload=payload, range_m=g.range_m, bearing_rad=g.bearing_rad,
                    range_sigma_m=min(max(noise.range_fraction * g.range_m, px * g.range_m_per_px, 1e-3), 10.0),
                    bearing_sigma_rad=max(noise.bearing_rad, px * g.bearing_rad_per_px),
                    sign_yaw_rad=g.sign_yaw_rad,
                    sign_yaw_sigma_rad=min(max(noise.sign_yaw_rad, px * g.sign_yaw_rad_per_px), MAX_SIGMA_RAD),
                    yaw_ambiguous=g.yaw_ambiguous, stamp=stamp)
