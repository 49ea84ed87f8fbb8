"""Motion and sighting models shared by every estimator (vectorised numpy).

Motion: the odometry motion model of Probabilistic Robotics (Thrun, Burgard,
Fox 2005, Table 5.6, variance form): rot1, trans, rot2 with noise that grows
with rotation and translation (alpha1..alpha4).

Sighting: the likelihood of reading a payload at (range, bearing, sign yaw)
sums over every sign in the map with that payload (the association is
ambiguous when payloads repeat), each term gated by visibility (range, field
of view, readable angle, line of sight through free space), plus a floor for
misreads. Sign line-of-sight is precomputed per sign as a raster, so a test
for thousands of poses is one index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import require
from ..mapmodel import MapModel, Sign
from .records import Sighting

TWO_PI = 2.0 * math.pi
LOS_RESOLUTION_M = 0.1


@dataclass(frozen=True)
class MotionModelConfig:
    """Odometry noise, variance form: var(rot1) = a1*rot1^2 + a2*trans^2, var(trans) = a3*trans^2 + a4*rot^2.

    Defaults: a Create3's wheel odometry drifts a few percent of distance and
    heading; we inflate to 10% (sqrt(0.01)) so that the filter tolerates the
    detours and slip of real corridors.
    """

    alpha1: float = 0.01  # rad^2 per rad^2 of rotation
    alpha2: float = 0.002  # rad^2 per m^2 of translation
    alpha3: float = 0.01  # m^2 per m^2 of translation
    alpha4: float = 0.0005  # m^2 per rad^2 of rotation

    def __post_init__(self):
        for name in ("alpha1", "alpha2", "alpha3", "alpha4"):
            require("motion", name, getattr(self, name), getattr(self, name) >= 0, "noise must be >= 0")


@dataclass(frozen=True)
class SightingModelConfig:
    """Camera and reading model. Noise floors inflate the reported noise (model error, map error)."""

    max_range_m: float = 4.0  # beyond this no sign is read
    half_fov_deg: float = 34.5  # OAK-D RGB horizontal FOV ~69 deg
    readable_angle_deg: float = 70.0  # max angle between sign normal and line of sight
    range_sigma_floor_m: float = 0.08
    range_sigma_fraction: float = 0.03  # plus this fraction of the range
    bearing_sigma_floor_deg: float = 2.0
    sign_yaw_sigma_floor_deg: float = 12.0
    use_sign_yaw: bool = True
    misread_probability: float = 0.02  # mass of the uniform floor

    def __post_init__(self):
        for name in ("max_range_m", "half_fov_deg", "readable_angle_deg", "range_sigma_floor_m",
                     "bearing_sigma_floor_deg", "sign_yaw_sigma_floor_deg"):
            require("sighting", name, getattr(self, name), getattr(self, name) > 0, "must be > 0")
        require("sighting", "misread_probability", self.misread_probability,
                0 < self.misread_probability < 1, "must be in (0, 1)")
        require("sighting", "half_fov_deg", self.half_fov_deg, self.half_fov_deg < 90, "must be < 90")


def wrap(a):
    """Angles to [-pi, pi); floor is several times faster than numpy's float modulo."""
    return a - TWO_PI * np.floor((a + np.pi) * (1.0 / TWO_PI))


def sample_motion(poses: np.ndarray, rot1: float, trans: float, rot2: float, cfg: MotionModelConfig,
                  rng: np.random.Generator) -> np.ndarray:
    """sample_motion_model_odometry for (N, 3) poses; returns new (N, 3) poses."""
    n = len(poses)
    sd_rot1 = math.sqrt(cfg.alpha1 * rot1**2 + cfg.alpha2 * trans**2)
    sd_trans = math.sqrt(cfg.alpha3 * trans**2 + cfg.alpha4 * (rot1**2 + rot2**2))
    sd_rot2 = math.sqrt(cfg.alpha1 * rot2**2 + cfg.alpha2 * trans**2)
    noise = rng.standard_normal((n, 3))
    r1 = rot1 + sd_rot1 * noise[:, 0]
    tr = trans + sd_trans * noise[:, 1]
    r2 = rot2 + sd_rot2 * noise[:, 2]
    heading = poses[:, 2] + r1
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + tr * np.cos(heading)
    out[:, 1] = poses[:, 1] + tr * np.sin(heading)
    out[:, 2] = wrap(heading + r2)
    return out


class SightingModel:
    """Likelihood of a sighting for many poses at once, and a sensor proposal for relocalisation."""

    def __init__(self, model: MapModel, cfg: SightingModelConfig = SightingModelConfig()):
        self.map = model
        self.cfg = cfg
        self.half_fov = math.radians(cfg.half_fov_deg)
        self.readable = math.radians(cfg.readable_angle_deg)
        self.signs = list(model.signs)
        self._sign_xy = np.array([[s.x, s.y] for s in self.signs]).reshape(-1, 2)
        self._sign_yaw = np.array([s.yaw for s in self.signs])
        self._index = {s.key: i for i, s in enumerate(self.signs)}
        self._build_line_of_sight()
        # density of a uniform misread over (range, bearing[, yaw]) space
        floor = cfg.misread_probability / (cfg.max_range_m * 2 * self.half_fov)
        self._floor_no_yaw = floor
        self._floor_yaw = floor / TWO_PI

    # -- line of sight rasters ----------------------------------------------------------
    def _build_line_of_sight(self) -> None:
        """Per sign, a raster of the cells that see it; shared by every model of the same map and range."""
        cache = self.map.__dict__.setdefault("_line_of_sight_cache", {})
        key = (self.cfg.max_range_m, LOS_RESOLUTION_M)
        if key in cache:
            self._los_x0, self._los_y0, self._los_shape, self._los = cache[key]
            return
        self._compute_line_of_sight()
        cache[key] = (self._los_x0, self._los_y0, self._los_shape, self._los)

    def _compute_line_of_sight(self) -> None:
        free = self.map.free
        res = LOS_RESOLUTION_M
        self._los_x0, self._los_y0 = free.x_min, free.y_min
        w = int(math.ceil((free.x_max - free.x_min) / res))
        h = int(math.ceil((free.y_max - free.y_min) / res))
        self._los_shape = (h, w)
        los = np.zeros((len(self.signs), h, w), bool)
        gx, gy = np.meshgrid(free.x_min + (np.arange(w) + 0.5) * res, free.y_min + (np.arange(h) + 0.5) * res)
        for i, s in enumerate(self.signs):
            near = (np.hypot(gx - s.x, gy - s.y) <= self.cfg.max_range_m + res) & free.contains(gx, gy)
            iy, ix = np.nonzero(near)
            pts = np.stack([gx[iy, ix], gy[iy, ix]], 1)
            # stop just short of the sign so that a sign flush with a wall still counts as seen
            end = np.array([s.x, s.y]) + 0.05 * (pts - [s.x, s.y]) / np.maximum(
                np.linalg.norm(pts - [s.x, s.y], axis=1, keepdims=True), 1e-9)
            los[i, iy, ix] = free.segment_clear(pts, end, step_m=0.05)
        self._los = los

    def line_of_sight(self, sign_idx: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        h, w = self._los_shape
        ix = np.floor((x - self._los_x0) / LOS_RESOLUTION_M).astype(np.int64)
        iy = np.floor((y - self._los_y0) / LOS_RESOLUTION_M).astype(np.int64)
        inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        return self._los[sign_idx, np.clip(iy, 0, h - 1), np.clip(ix, 0, w - 1)] & inside

    # -- the measurement ----------------------------------------------------------------
    def matching(self, command, sign_id: str | None) -> np.ndarray:
        """Indices of the signs that could have produced this payload."""
        return np.array([i for i, s in enumerate(self.signs)
                         if s.command == command and (sign_id is None or s.sign_id == sign_id)], dtype=np.int64)

    def sigmas(self, z: Sighting, inflate: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[float, float, float]:
        """Range, bearing and sign-yaw sigmas: reported noise, model floors, plus optional extra variances."""
        c = self.cfg
        sr = math.sqrt(z.range_sigma_m**2 + (c.range_sigma_floor_m + c.range_sigma_fraction * z.range_m) ** 2
                       + inflate[0])
        sb = math.sqrt(z.bearing_sigma_rad**2 + math.radians(c.bearing_sigma_floor_deg) ** 2 + inflate[1])
        sy = math.sqrt(z.sign_yaw_sigma_rad**2 + math.radians(c.sign_yaw_sigma_floor_deg) ** 2 + inflate[2])
        return sr, sb, sy

    def uses_yaw(self, z: Sighting) -> bool:
        return self.cfg.use_sign_yaw and z.sign_yaw_rad is not None

    def peak_density(self, z: Sighting) -> float:
        """The likelihood of a perfectly predicted sighting: scales likelihoods to [0, ~1] across sightings."""
        sr, sb, sy = self.sigmas(z)
        peak = 1.0 / (TWO_PI * sr * sb)
        return peak / (math.sqrt(TWO_PI) * sy) if self.uses_yaw(z) else peak

    def floor(self, z: Sighting) -> float:
        return self._floor_yaw if self.uses_yaw(z) else self._floor_no_yaw

    def expected(self, poses: np.ndarray, idx: np.ndarray):
        """Predicted (range, bearing, sign yaw, visible) of signs idx from (N, 3) poses, each (N, S)."""
        shape = (len(poses), len(idx))
        pi, si = (a.ravel() for a in np.indices(shape))
        r, b, yaw, vis = self._expected_pairs(poses[pi], idx[si])
        return r.reshape(shape), b.reshape(shape), yaw.reshape(shape), vis.reshape(shape)

    def _expected_pairs(self, poses: np.ndarray, sign_idx: np.ndarray):
        """Range, bearing, relative sign yaw and visibility for paired rows (pose k, sign k)."""
        dx = self._sign_xy[sign_idx, 0] - poses[:, 0]
        dy = self._sign_xy[sign_idx, 1] - poses[:, 1]
        rng_ = np.hypot(dx, dy)
        los_dir = np.arctan2(dy, dx)
        bearing = wrap(los_dir - poses[:, 2])
        sign_yaw = self._sign_yaw[sign_idx]
        rel_yaw = wrap(sign_yaw - poses[:, 2] - np.pi)  # relative to the reverse optical axis
        incidence = np.abs(wrap(sign_yaw - los_dir - np.pi))  # sign normal vs line of sight
        visible = (rng_ <= self.cfg.max_range_m) & (np.abs(bearing) <= self.half_fov) & (incidence <= self.readable)
        visible &= self.line_of_sight(sign_idx, poses[:, 0], poses[:, 1])
        return rng_, bearing, rel_yaw, visible

    def per_sign_likelihood(self, poses: np.ndarray, z: Sighting, idx: np.ndarray,
                            inflate: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """(N, S) visible-gated Gaussian density of the sighting for each pose and candidate sign."""
        return self.per_sign_terms(poses, z, idx, inflate)[0]

    def per_sign_terms(self, poses: np.ndarray, z: Sighting, idx: np.ndarray,
                       inflate: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """(likelihood, visible), each (N, S), for each pose and candidate sign.

        ``inflate`` adds variances to (range, bearing, yaw): a grid filter uses
        it to average the likelihood over its cells instead of sampling it at
        their centres.

        Only (pose, sign) pairs within max range are evaluated: a tracked cloud
        is near one sign, so this is ~S times cheaper than the dense product.
        """
        out = np.zeros((len(poses), len(idx)))
        seen = np.zeros((len(poses), len(idx)), bool)
        if len(poses) == 0:
            return out, seen
        # cull signs out of range of the whole cloud's bounding box first (a tracked cloud is compact)
        lo, hi = poses[:, :2].min(0), poses[:, :2].max(0)
        gap = np.maximum(np.maximum(lo - self._sign_xy[idx], self._sign_xy[idx] - hi), 0.0)
        near = np.nonzero((gap**2).sum(1) <= self.cfg.max_range_m**2)[0]
        if len(near) == 0:
            return out, seen
        dx = self._sign_xy[idx[near], 0][None, :] - poses[:, 0:1]
        dy = self._sign_xy[idx[near], 1][None, :] - poses[:, 1:2]
        pi, si = np.nonzero(dx * dx + dy * dy <= self.cfg.max_range_m**2)
        si = near[si]
        if len(pi) == 0:
            return out, seen
        sr, sb, sy = self.sigmas(z, inflate)
        r, b, yaw, vis = self._expected_pairs(poses[pi], idx[si])
        log_l = -0.5 * (((r - z.range_m) / sr) ** 2 + (wrap(b - z.bearing_rad) / sb) ** 2)
        norm = 1.0 / (TWO_PI * sr * sb)
        if self.uses_yaw(z):
            e1 = wrap(yaw - z.sign_yaw_rad) / sy
            if z.yaw_ambiguous:  # the planar pose flip: +yaw and -yaw equally likely
                e2 = wrap(yaw + z.sign_yaw_rad) / sy
                yaw_term = 0.5 * (np.exp(-0.5 * e1**2) + np.exp(-0.5 * e2**2))
            else:
                yaw_term = np.exp(-0.5 * e1**2)
            lik = norm / (math.sqrt(TWO_PI) * sy) * np.exp(log_l) * yaw_term
        else:
            lik = norm * np.exp(log_l)
        out[pi, si] = np.where(vis, lik, 0.0)
        seen[pi, si] = vis
        return out, seen

    def likelihood(self, poses: np.ndarray, z: Sighting, idx: np.ndarray) -> np.ndarray:
        """p(z | pose) for (N, 3) poses: floor + sum over candidate signs."""
        if len(idx) == 0:
            return np.full(len(poses), self.floor(z))
        return self.floor(z) + self.per_sign_likelihood(poses, z, idx).sum(1)

    # -- sensor proposal (for relocalisation from a single sighting) ---------------------
    def sample_poses(self, z: Sighting, idx: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """n poses from q(x) = mean over candidate signs of the pose distribution the sighting implies.

        For sign s: r ~ N(range, sr), b ~ N(bearing, sb). With a sign yaw y
        (either sign when ambiguous), the relative yaw is drawn from N(+-y, sy)
        and fixes the direction psi from the sign to the robot: with robot yaw
        t, b = psi + pi - t and rel = sign_yaw - t - pi, so psi = sign_yaw + b -
        rel. Without one, psi is uniform over the sign's readable cone. The
        robot is at s + r (cos psi, sin psi) with yaw psi + pi - b.
        """
        sr, sb, sy = self.sigmas(z)
        strata = np.arange(n)
        which = idx[strata % len(idx)]  # stratified: equal share per candidate sign
        r = np.abs(z.range_m + sr * rng.standard_normal(n))
        b = z.bearing_rad + sb * rng.standard_normal(n)
        if self.uses_yaw(z):
            flip = np.where((strata // len(idx)) % 2 == 0, 1.0, -1.0) if z.yaw_ambiguous else 1.0
            rel_yaw = flip * z.sign_yaw_rad + sy * rng.standard_normal(n)
            psi = self._sign_yaw[which] + b - rel_yaw
        else:
            psi = self._sign_yaw[which] + self.readable * (2 * rng.random(n) - 1)
        x = self._sign_xy[which, 0] + r * np.cos(psi)
        y = self._sign_xy[which, 1] + r * np.sin(psi)
        return np.stack([x, y, wrap(psi + np.pi - b)], 1)

    def proposal_density(self, poses: np.ndarray, z: Sighting, idx: np.ndarray) -> np.ndarray:
        """q(x) of ``sample_poses`` at (N, 3) poses.

        The change of variables (r, b, rel_yaw) -> (x, y, yaw) has Jacobian r,
        (r, b, psi) -> (x, y, yaw) too, so q is the measurement density at the
        pose's predicted measurement divided by its range.
        """
        sr, sb, sy = self.sigmas(z)
        sx = self._sign_xy[idx, 0][None, :]
        sy_ = self._sign_xy[idx, 1][None, :]
        dx = poses[:, 0:1] - sx
        dy = poses[:, 1:2] - sy_
        r = np.maximum(np.hypot(dx, dy), 1e-6)
        psi = np.arctan2(dy, dx)
        b = wrap(psi + np.pi - poses[:, 2:3])
        dens = (np.exp(-0.5 * ((r - z.range_m) / sr) ** 2) / (math.sqrt(TWO_PI) * sr)
                * np.exp(-0.5 * (wrap(b - z.bearing_rad) / sb) ** 2) / (math.sqrt(TWO_PI) * sb) / r)
        if self.uses_yaw(z):
            rel_yaw = wrap(self._sign_yaw[idx][None, :] - poses[:, 2:3] - np.pi)
            g = np.exp(-0.5 * (wrap(rel_yaw - z.sign_yaw_rad) / sy) ** 2)
            if z.yaw_ambiguous:
                g = 0.5 * (g + np.exp(-0.5 * (wrap(rel_yaw + z.sign_yaw_rad) / sy) ** 2))
            dens = dens * g / (math.sqrt(TWO_PI) * sy)
        else:
            in_cone = np.abs(wrap(psi - self._sign_yaw[idx][None, :])) <= self.readable
            dens = np.where(in_cone, dens / (2 * self.readable), 0.0)
        return dens.mean(1)

    def sign_index(self, sign: Sign) -> int:
        return self._index[sign.key]
