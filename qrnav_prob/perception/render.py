"""A camera renderer for the simulator and the tests: real pixels of the map's signs.

Walls are ray-cast through the map's free space column by column (so they
occlude signs behind them), the floor and ceiling are shaded, and every sign
the camera can see is drawn as a real QR code (OpenCV's encoder), warped by
its perspective onto the frame at 2x supersampling and area-averaged down, as
a sensor integrates light. Optional degradations: blur, motion blur, noise,
uneven lighting, low contrast, JPEG artefacts. Seeded through ``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from ..mapmodel import MapModel, Sign
from ..profiles.camera import CameraIntrinsics, CameraProfile

QUIET_MODULES = 4  # white border printed around the code, in modules
SUPERSAMPLE = 2


@dataclass(frozen=True)
class Degradation:
    blur_sigma_px: float = 0.0
    motion_blur_px: float = 0.0  # length of a horizontal smear (turning robot)
    noise_sigma: float = 0.0  # grey levels
    lighting_gradient: float = 0.0  # 0..1: darkening from one side of the frame to the other
    contrast: float = 1.0  # 1: full, 0.3: washed out
    jpeg_quality: int = 0  # 0: off

    @property
    def any(self) -> bool:
        return bool(self.blur_sigma_px or self.motion_blur_px or self.noise_sigma or self.lighting_gradient
                    or self.contrast != 1.0 or self.jpeg_quality)


REALISTIC = Degradation(blur_sigma_px=0.6, noise_sigma=4.0, lighting_gradient=0.3, contrast=0.8, jpeg_quality=80)
SIGN_CENTRE_HEIGHT_M = 0.35  # signs hang with their centre this high above the floor


def degradation_for(profile: CameraProfile, angular_speed_rad_s: float = 0.0) -> Degradation:
    """A profile's frame degradations, with the motion blur of turning at angular_speed_rad_s during the exposure."""
    blur = abs(angular_speed_rad_s) * profile.exposure_s * profile.intrinsics.fx
    return Degradation(profile.blur_sigma_px, blur, profile.noise_sigma, profile.lighting_gradient, profile.contrast,
                       profile.jpeg_quality)


def _disc_hits(ox, oy, r2, x, y, directions) -> np.ndarray:
    """Distance along each direction from (x, y) to the first of the discs (centres ox, oy; radii^2 r2), inf if none."""
    dx, dy = np.cos(directions)[:, None], np.sin(directions)[:, None]
    along = (ox - x)[None, :] * dx + (oy - y)[None, :] * dy
    perp2 = ((ox - x) ** 2 + (oy - y) ** 2)[None, :] - along**2
    gap = r2[None, :] - perp2
    hit = (along > 0) & (gap > 0)
    dist = np.where(hit, np.maximum(0.0, along - np.sqrt(np.maximum(gap, 0.0))), np.inf)
    return dist.min(1) if dist.shape[1] else np.full(len(directions), np.inf)


@lru_cache(maxsize=64)
def qr_sheet(payload: str, px_per_module: int = 8) -> np.ndarray:
    """The printed sheet: the code with a QUIET_MODULES white border, grey uint8."""
    code = cv2.QRCodeEncoder.create().encode(payload)  # includes a 2-module border
    modules = code.shape[0] - 4
    code = code[2:-2, 2:-2]
    sheet = np.full((modules + 2 * QUIET_MODULES,) * 2, 255, np.uint8)
    sheet[QUIET_MODULES:QUIET_MODULES + modules, QUIET_MODULES:QUIET_MODULES + modules] = code
    return cv2.resize(sheet, None, fx=px_per_module, fy=px_per_module, interpolation=cv2.INTER_NEAREST)


@lru_cache(maxsize=256)
def code_modules(payload: str) -> int:
    return cv2.QRCodeEncoder.create().encode(payload).shape[0] - 4


class CameraRenderer:
    def __init__(self, model: MapModel, intrinsics: CameraIntrinsics | None = None, camera_height_m: float = 0.25,
                 sign_height_m: float = SIGN_CENTRE_HEIGHT_M, wall_height_m: float = 2.5, max_depth_m: float = 15.0):
        self.map = model
        self.k = intrinsics or CameraIntrinsics()
        self.cam_h = camera_height_m
        self.sign_h = sign_height_m
        self.wall_h = wall_height_m
        self.max_depth = max_depth_m

    @classmethod
    def for_profile(cls, model: MapModel, profile: CameraProfile) -> CameraRenderer:
        return cls(model, profile.intrinsics, camera_height_m=profile.mount_height_m)

    # -- geometry ------------------------------------------------------------------------------
    def project(self, pose, points_xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel (u, v) of world points and their depth along the optical axis."""
        x, y, yaw = (float(v) for v in pose)
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = points_xyz[:, 0] - x, points_xyz[:, 1] - y
        zc = dx * c + dy * s  # ahead
        xc = dx * s - dy * c  # to the right
        yc = self.cam_h - points_xyz[:, 2]  # down
        f = self.k.fx
        z = np.maximum(zc, 1e-6)
        uv = np.empty((len(zc), 2))
        uv[:, 0] = self.k.width / 2 + f * xc / z
        uv[:, 1] = self.k.height / 2 + f * yc / z
        return uv, zc

    def sign_corners_3d(self, sign: Sign, with_quiet_zone: bool = False) -> np.ndarray:
        """TL, TR, BR, BL of the code (or the whole sheet) in the world, as seen from the front."""
        half = sign.size_m / 2
        if with_quiet_zone:
            half *= (code_modules(sign.payload) + 2 * QUIET_MODULES) / code_modules(sign.payload)
        right = np.array([-math.sin(sign.yaw), math.cos(sign.yaw)])
        c = np.array([sign.x, sign.y])
        tl, tr = c - half * right, c + half * right
        z_top, z_bot = self.sign_h + half, self.sign_h - half
        return np.array([[*tl, z_top], [*tr, z_top], [*tr, z_bot], [*tl, z_bot]])

    def visible(self, pose, sign: Sign, obstacles=()) -> bool:
        x, y, _ = pose
        to_cam = np.array([x - sign.x, y - sign.y])
        if to_cam @ [math.cos(sign.yaw), math.sin(sign.yaw)] <= 0:
            return False  # seen from behind
        _, depth = self.project(pose, self.sign_corners_3d(sign, True))
        if np.any(depth < 0.05):
            return False
        start = np.array([x, y])
        end = np.array([sign.x, sign.y]) + 0.05 * to_cam / max(np.linalg.norm(to_cam), 1e-9)
        if obstacles:
            ox, oy, r = (np.array(v, float) for v in zip(*obstacles, strict=True))
            d = math.hypot(sign.x - x, sign.y - y)
            if _disc_hits(ox, oy, r * r, x, y, np.array([math.atan2(sign.y - y, sign.x - x)]))[0] < d:
                return False
        return bool(self.map.free.segment_clear(start[None], end[None], step_m=0.05)[0])

    # -- pixels --------------------------------------------------------------------------------
    def _background(self, pose, obstacles=()) -> np.ndarray:
        w, h = self.k.width * SUPERSAMPLE, self.k.height * SUPERSAMPLE
        f = self.k.fx * SUPERSAMPLE
        u = np.arange(w) + 0.5
        ang = np.arctan((w / 2 - u) / f)  # left positive
        yaw = pose[2] + ang
        steps = np.arange(0.05, self.max_depth, 0.04)
        xs = pose[0] + np.cos(yaw)[None, :] * steps[:, None]
        ys = pose[1] + np.sin(yaw)[None, :] * steps[:, None]
        free = self.map.free.contains(xs, ys)
        hit = np.argmax(~free, axis=0)
        dist = np.where((~free).any(0), steps[hit], self.max_depth)
        if obstacles:  # discs (people, boxes) stand from the floor up like walls
            ox, oy, r = (np.array(v, float) for v in zip(*obstacles, strict=True))
            dist = np.minimum(dist, _disc_hits(ox, oy, r * r, pose[0], pose[1], yaw))
        depth = np.maximum(dist * np.cos(ang), 0.05)
        v = np.arange(h)[:, None] + 0.5
        v_floor = h / 2 + f * self.cam_h / depth
        v_ceil = h / 2 - f * (self.wall_h - self.cam_h) / depth
        shade = np.clip(200 - 9 * depth, 90, 200)
        img = np.where(v < v_ceil[None, :], 225.0, shade[None, :])
        floor = 120 + 60 * np.clip((v - h / 2) / (h / 2), 0, 1)
        img = np.where(v > v_floor[None, :], floor, img)
        # vertical edges where the wall depth jumps: doors and corners read as lines
        edge = np.abs(np.diff(depth, prepend=depth[0])) > 0.3
        img[:, edge] *= 0.7
        return img.astype(np.float32)

    def render(self, pose, rng: np.random.Generator | None = None,
               degradation: Degradation = Degradation(), obstacles=()) -> np.ndarray:
        """A BGR uint8 frame seen from camera pose (x, y, yaw); ``obstacles``: (x, y, radius) discs."""
        pose = np.asarray(pose, float)
        canvas = self._background(pose, obstacles)
        order = sorted(self.map.signs, key=lambda s: -math.hypot(s.x - pose[0], s.y - pose[1]))
        for sign in order:
            if math.hypot(sign.x - pose[0], sign.y - pose[1]) > self.max_depth or \
                    not self.visible(pose, sign, obstacles):
                continue
            sheet = qr_sheet(sign.payload).astype(np.float32) * 0.82 + 25  # paper is not pure white, ink not black
            uv, _ = self.project(pose, self.sign_corners_3d(sign, True))
            s = sheet.shape[0]
            src = np.float32([[0, 0], [s, 0], [s, s], [0, s]])
            H = cv2.getPerspectiveTransform(src, np.float32(uv * SUPERSAMPLE))
            size = (canvas.shape[1], canvas.shape[0])
            warped = cv2.warpPerspective(sheet, H, size, flags=cv2.INTER_AREA, borderValue=0)
            mask = cv2.warpPerspective(np.ones_like(sheet), H, size, flags=cv2.INTER_LINEAR, borderValue=0)
            canvas = canvas * (1 - mask) + warped * mask
        img = cv2.resize(canvas, (self.k.width, self.k.height), interpolation=cv2.INTER_AREA)
        img = self._degrade(img, rng or np.random.default_rng(0), degradation)
        return cv2.cvtColor(np.clip(img, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)

    def _degrade(self, img: np.ndarray, rng: np.random.Generator, d: Degradation) -> np.ndarray:
        if d.lighting_gradient:
            ramp = np.linspace(1.0, 1.0 - d.lighting_gradient, img.shape[1], dtype=np.float32)
            img = img * ramp[None, :]
        if d.contrast != 1.0:
            img = 128 + (img - 128) * d.contrast
        if d.blur_sigma_px:
            img = cv2.GaussianBlur(img, (0, 0), d.blur_sigma_px)
        if d.motion_blur_px >= 1:
            n = int(round(d.motion_blur_px))
            img = cv2.filter2D(img, -1, np.full((1, n), 1.0 / n, np.float32))
        if d.noise_sigma:
            img = img + rng.normal(0, d.noise_sigma, img.shape).astype(np.float32)
        if d.jpeg_quality:
            ok, buf = cv2.imencode(".jpg", np.clip(img, 0, 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY,
                                                                                   d.jpeg_quality])
            img = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE).astype(np.float32)
        return img
