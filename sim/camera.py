"""The simulated camera: what the robot's reader would read in a frame, with the world's own view of the signs.

Two kinds, the same interface (``read`` -> readings, each a Sighting with the
map sign it truly came from, for the scorer):

- ``AnalyticCamera``: no pixels. A sign is in view when its printed sheet
  (quiet zone included) projects inside the frame (both fields of view, the
  camera's and the sign's heights), its face is turned to the camera, and the
  line from the camera to it passes walls and obstacles; it is read with the
  probability the profile's fitted detection model gives (pixels per module,
  incidence, turn rate); what it reads is the code's projected corners with
  the fitted corner noise, through the reader's own pose solver (so errors,
  yaw flips and the noise reported grow as the code shrinks in the frame).
  None of this is the estimators' model of the camera, which has gates and a
  Gaussian sighting model of their own.
- ``RenderedCamera``: real frames through the project's reader (the camera
  node's pipeline), rendered only when some sign could be in view (a frame
  with no code reads nothing).

Sightings report the noise the camera node reports (``NoiseModel``), not the
world's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qrnav_prob.angles import wrap
from qrnav_prob.errors import ConfigError
from qrnav_prob.mapmodel import MapModel
from qrnav_prob.perception.geometry import NoiseModel, sighting_from_corners
from qrnav_prob.perception.pipeline import FrameReader
from qrnav_prob.perception.render import (
    QUIET_MODULES,
    SIGN_CENTRE_HEIGHT_M,
    CameraRenderer,
    code_modules,
    degradation_for,
)
from qrnav_prob.profiles.camera import CameraProfile
from qrnav_prob.profiles.detection import DetectionModel
from qrnav_prob.records import Sighting

from . import kernels

MIN_PROBABILITY = 1e-3  # signs the detection model reads less often than this are not drawn at all
MAX_INCIDENCE_RAD = math.radians(85.0)  # beyond this the printed face is edge-on
LOS_STEP_M = 0.05  # the line of sight is tested this often along the way


@dataclass(frozen=True)
class Reading:
    sighting: Sighting
    sign: int  # index of the map sign truly read


_NONE_IN_VIEW = (np.zeros(0, np.int64), *(np.zeros(0) for _ in range(4)))
for _a in _NONE_IN_VIEW:
    _a.flags.writeable = False


class SignView:
    """The world's geometry of the map's signs for one camera profile (vectorised over signs)."""

    def __init__(self, model: MapModel, profile: CameraProfile):
        self.map = model
        self.profile = profile
        k = profile.intrinsics
        self.fx, self.w, self.h = k.fx, k.width, k.height
        self.xy = np.array([[s.x, s.y] for s in model.signs]).reshape(-1, 2)
        self.yaw = np.array([s.yaw for s in model.signs])
        self.size = np.array([s.size_m for s in model.signs])
        self.modules = np.array([code_modules(s.payload) for s in model.signs])
        self.half_sheet = self.size / 2 * (self.modules + 2 * QUIET_MODULES) / self.modules
        self.cam_h = profile.mount_height_m
        free = model.free
        self._camera_and_raster = (float(self.fx), float(self.w), float(self.h), float(self.cam_h),
                                   SIGN_CENTRE_HEIGHT_M, MAX_INCIDENCE_RAD, free.raster_flat, free.width,
                                   free.height, free.x_min, free.y_min, free.resolution, LOS_STEP_M)

    def in_view(self, pose: np.ndarray, discs, reach_m: float):
        """(sign indices, range, bearing, relative yaw, incidence) of the signs the camera sees whole.

        Whole: its printed sheet (quiet zone included) projects inside the
        frame at the sign's and the camera's heights, its face is turned to the
        camera (incidence under MAX_INCIDENCE_RAD), and the segment from the
        camera to it stays in free space and misses every disc (obstacle).
        """
        disc_array = np.asarray(discs, float).reshape(-1, 3)
        x, y, yaw = (float(v) for v in pose)
        seen, geometry = kernels.signs_in_view(self.xy, self.yaw, self.half_sheet, x, y, yaw, float(reach_m),
                                               *self._camera_and_raster, disc_array)
        if not np.count_nonzero(seen):  # (most frames)
            return _NONE_IN_VIEW
        idx = np.nonzero(seen)[0]
        g = geometry[idx]
        return idx, g[:, 0], g[:, 1], g[:, 2], g[:, 3]


class AnalyticCamera:
    def __init__(self, model: MapModel, profile: CameraProfile, detection: DetectionModel | None = None,
                 reported_noise: NoiseModel | None = None, certain: bool = False):
        self.view = SignView(model, profile)
        self.map = model
        self.detection = detection or DetectionModel.load(profile.name)
        m = self.detection
        self.noise = reported_noise or NoiseModel.measured(m.range_fraction, m.bearing_rad, m.sign_yaw_rad)
        self.intrinsics = profile.intrinsics
        self.projector = CameraRenderer.for_profile(model, profile)  # where a code's corners fall; no pixels
        self._corners_3d = [self.projector.sign_corners_3d(s) for s in model.signs]
        self.certain = certain  # read every sign in view (scripted tests that want no chance in detection)
        sizes = self.view.size
        self.reach_m = float(max(self.detection.range_for(MIN_PROBABILITY, float(sz), int(m))
                                 for sz, m in zip(sizes, self.view.modules, strict=True))) if len(sizes) else 0.0

    def read(self, pose, angular_speed: float, discs, rng: np.random.Generator, t: float) -> list[Reading]:
        idx, r, _, _, incidence = self.view.in_view(np.asarray(pose, float), discs, self.reach_m)
        if len(idx) == 0:
            return []
        m = self.detection
        if self.certain:
            read = np.ones(len(idx), bool)
        else:
            ppm = m.px_per_module(r, self.view.size[idx], self.view.modules[idx])
            read = rng.random(len(idx)) < m.probability(ppm, incidence, angular_speed)
        out = []
        for j in np.nonzero(read)[0]:
            sign = self.map.signs[int(idx[j])]
            # the code's corners where the frame would show them, with the fitted corner noise, through the
            # reader's own pose solver: errors (and flips, and what the sighting reports) grow as the code shrinks
            corners, _ = self.projector.project(pose, self._corners_3d[int(idx[j])])
            corners = corners + m.corner_px * rng.standard_normal(corners.shape)
            z = sighting_from_corners(sign.payload, corners, self.intrinsics, sign.size_m, self.noise, stamp=t)
            if z is not None:
                out.append(Reading(z, int(idx[j])))
        return out


class RenderedCamera:
    def __init__(self, model: MapModel, profile: CameraProfile, sign_size_m: float = 0.20,
                 detection: DetectionModel | None = None):
        self.map = model
        self.profile = profile
        self.view = SignView(model, profile)
        self.renderer = CameraRenderer.for_profile(model, profile)
        detection = detection or _maybe(profile.name)
        noise = NoiseModel.measured(detection.range_fraction, detection.bearing_rad, detection.sign_yaw_rad) \
            if detection else NoiseModel()
        self.reader = FrameReader(profile.hfov_deg, sign_size_m, noise)
        self.reach_m = 12.0 if detection is None else float(
            max(detection.range_for(MIN_PROBABILITY, float(sz), int(m))
                for sz, m in zip(self.view.size, self.view.modules, strict=True)))
        self.frames_rendered = 0

    def read(self, pose, angular_speed: float, discs, rng: np.random.Generator, t: float) -> list[Reading]:
        pose = np.asarray(pose, float)
        idx, _, bearing, _, _ = self.view.in_view(pose, discs, self.reach_m)
        if len(idx) == 0:  # nothing a frame could show: the reader would read nothing
            return []
        frame = self.renderer.render(pose, rng, degradation_for(self.profile, angular_speed), obstacles=discs)
        self.frames_rendered += 1
        out = []
        for z in self.reader.read(frame, t).sightings:
            same = [j for j, i in enumerate(idx) if self.map.signs[int(i)].payload == z.payload]
            if not same:
                continue  # a code the world did not show (never seen: the reader makes no such misread)
            j = min(same, key=lambda j: abs(wrap(bearing[j] - z.bearing_rad)))
            out.append(Reading(z, int(idx[j])))
        return out


def _maybe(profile: str) -> DetectionModel | None:
    try:
        return DetectionModel.load(profile)
    except ConfigError:
        return None


def make_camera(kind: str, model: MapModel, profile: CameraProfile, sign_size_m: float = 0.20):
    return AnalyticCamera(model, profile) if kind == "analytic" else RenderedCamera(model, profile, sign_size_m)
