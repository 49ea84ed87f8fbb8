"""Range, bearing and sign yaw from a code's four corners (solvePnP, IPPE_SQUARE).

A planar square seen from one view has two poses that reproject almost
equally well (the yaw flip). IPPE returns both; when their reprojection
errors are close we report the sign yaw as ambiguous instead of a wrong
certainty, and the estimators weigh both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import ConfigError
from ..profiles.camera import CameraIntrinsics
from ..profiles.detection import DetectionModel
from ..records import Sighting

AMBIGUITY_RATIO = 2.0  # second-best / best reprojection error below this: the yaw flip is undecided


@dataclass(frozen=True)
class NoiseModel:
    """1-sigma noise a sighting reports: by default a little wider than `qrnav bench perception --fit` measures
    on the shipped profiles (range 0.8-0.9%, bearing 0.03-0.07 deg, sign yaw 1.6-1.9 deg, 68th percentiles);
    ``for_profile`` takes a profile's own measurement."""

    range_fraction: float = 0.01
    bearing_rad: float = math.radians(0.3)
    sign_yaw_rad: float = math.radians(3.0)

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


def geometry_from_corners(corners: np.ndarray, intrinsics: CameraIntrinsics, size_m: float) -> SignGeometry | None:
    """Pose of a square code of side size_m from its TL, TR, BR, BL pixel corners; None if degenerate."""
    c = np.asarray(corners, np.float64).reshape(4, 2)
    if not np.all(np.isfinite(c)) or cv2.contourArea(c.astype(np.float32)) < 4.0:
        return None
    h = size_m / 2
    obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], np.float64)
    ok, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, c, intrinsics.matrix, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok or len(tvecs) == 0:
        return None
    errs = np.asarray(errs, float).ravel()
    order = np.argsort(errs)
    best = order[0]
    t = np.asarray(tvecs[best], float).ravel()
    rng = math.hypot(t[0], t[2])
    bearing = math.atan2(-t[0], t[2])
    yaws = [_sign_yaw(rvecs[i]) for i in order]
    ambiguous = len(order) > 1 and errs[order[1]] < AMBIGUITY_RATIO * max(errs[best], 1e-3)
    return SignGeometry(rng, bearing, yaws[0], bool(ambiguous), float(errs[best]))


def _sign_yaw(rvec) -> float:
    """Sign facing direction relative to the reverse optical axis (0: looking straight back)."""
    R, _ = cv2.Rodrigues(np.asarray(rvec, float))
    f = R[:, 2]  # the object's z axis (x right, y up on the print) points out of the printed face
    alpha = math.atan2(-f[0], f[2])  # facing direction relative to the camera's heading (left positive)
    return (alpha - math.pi + math.pi) % (2 * math.pi) - math.pi


def sighting_from_corners(payload: str, corners: np.ndarray, intrinsics: CameraIntrinsics, size_m: float,
                          noise: NoiseModel = NoiseModel(), stamp: float = 0.0) -> Sighting | None:
    g = geometry_from_corners(corners, intrinsics, size_m)
    if g is None:
        return None
    return Sighting(payload=payload, range_m=g.range_m, bearing_rad=g.bearing_rad,
                    range_sigma_m=max(noise.range_fraction * g.range_m, 1e-3), bearing_sigma_rad=noise.bearing_rad,
                    sign_yaw_rad=g.sign_yaw_rad, sign_yaw_sigma_rad=noise.sign_yaw_rad,
                    yaw_ambiguous=g.yaw_ambiguous, stamp=stamp)
