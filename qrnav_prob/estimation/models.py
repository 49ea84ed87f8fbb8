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

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..config import require
from ..freespace import raster_box_all, raster_flat_index
from ..mapmodel import MapModel, Sign
from .quasi_random import grouped_uniform_points, normal_from_uniform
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

    def variances(self, rot1: float, trans: float, rot2: float) -> tuple[float, float, float]:
        """Noise variances of (rot1, trans, rot2) for one increment (Probabilistic Robotics Table 5.6)."""
        return (self.alpha1 * rot1**2 + self.alpha2 * trans**2,
                self.alpha3 * trans**2 + self.alpha4 * (rot1**2 + rot2**2),
                self.alpha1 * rot2**2 + self.alpha2 * trans**2)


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
        require("sighting", "readable_angle_deg", self.readable_angle_deg, self.readable_angle_deg < 90,
                "must be < 90 (a sign is not read edge-on or from behind)")


def wrap(a):
    """Angles to [-pi, pi); floor is several times faster than numpy's float modulo."""
    return a - TWO_PI * np.floor((a + np.pi) * (1.0 / TWO_PI))


_NO_PAIRS = tuple(np.zeros(0, dtype) for dtype in (np.int64, np.int64, np.float64))
for _a in _NO_PAIRS:
    _a.flags.writeable = False


@functools.lru_cache(maxsize=8)
def _every_row(n: int) -> np.ndarray:
    """arange(n), read-only and cached: the pair rows when every pose sees its one candidate sign."""
    rows = np.arange(n, dtype=np.int64)
    rows.flags.writeable = False
    return rows


def standard_normal(rng: np.random.Generator, rows: int, n: int) -> np.ndarray:
    """(rows, n) standard normal draws in float32, by Box-Muller from ``rng``'s uniforms.

    The particle filter's motion and kernel noise: numpy's ziggurat costs ~15 ns
    a draw here, four float32 uniforms-and-SIMD-transcendentals ~5 ns. float32
    uniforms (24 bits) cut the tails at 5.8 sigma, irrelevant for motion noise.
    """
    half = (rows * n + 1) // 2
    u = rng.random((2, half), dtype=np.float32)
    radius = np.sqrt(-2.0 * np.log1p(-u[0]))  # u < 1, so log1p(-u) is finite
    angle = np.multiply(u[1], np.float32(TWO_PI), out=u[1])
    out = np.empty(2 * half, np.float32)
    np.multiply(radius, np.cos(angle), out=out[:half])
    np.multiply(radius, np.sin(angle, out=angle), out=out[half:])
    return out[: rows * n].reshape(rows, n)


def sample_motion(poses: np.ndarray, rot1: float, trans: float, rot2: float, cfg: MotionModelConfig,
                  rng: np.random.Generator, strata: np.ndarray | None = None) -> np.ndarray:
    """sample_motion_model_odometry for (N, 3) poses; returns new (N, 3) poses.

    ``strata``: an int per pose; poses with the same one share their noise draws (common random numbers: see
    ``SightingModel.proposal_strata``).
    """
    rot1, trans, rot2 = float(rot1), float(trans), float(rot2)
    sd_rot1, sd_trans, sd_rot2 = (math.sqrt(v) for v in cfg.variances(rot1, trans, rot2))
    if strata is None:
        noise = standard_normal(rng, 3, len(poses))
    else:
        noise = standard_normal(rng, 3, int(strata.max()) + 1)[:, strata]
    heading = poses[:, 2] + (rot1 + sd_rot1 * noise[0])
    tr = trans + sd_trans * noise[1]
    direction = heading.astype(np.float32)  # float32 cos / sin: SIMD, ~5x faster; ample for a step of < 1 m
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + tr * np.cos(direction)
    out[:, 1] = poses[:, 1] + tr * np.sin(direction)
    out[:, 2] = wrap(heading + (rot2 + sd_rot2 * noise[2]))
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
        self._sign_normal = np.stack([np.cos(self._sign_yaw), np.sin(self._sign_yaw)], 1).reshape(-1, 2)
        self._sign_xy32 = self._sign_xy.astype(np.float32)
        self._sign_normal32 = self._sign_normal.astype(np.float32)
        self._tan_half_fov = math.tan(self.half_fov)
        self._cos_readable_sq = math.cos(self.readable) ** 2
        self._index = {s.key: i for i, s in enumerate(self.signs)}
        self._matching: dict[tuple, np.ndarray] = {}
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
        self._los_x0, self._los_y0 = float(free.x_min), float(free.y_min)  # Python floats keep float32 float32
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

    def line_of_sight(self, sign_idx, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether sign sign_idx (one index, or one per point) is in line of sight from each point."""
        h, w = self._los_shape
        flat = raster_flat_index(x, y, self._los_x0, self._los_y0, LOS_RESOLUTION_M, w, h)
        if np.ndim(sign_idx) == 0:
            return np.take(self._los[sign_idx].ravel(), flat)
        return np.take(self._los.ravel(), flat + np.asarray(sign_idx) * (h * w))

    def sees_from_box(self, sign_idx: int, lo_x, hi_x, lo_y, hi_y) -> bool:
        """True when sign sign_idx is in line of sight from every point of the box (as line_of_sight says)."""
        return raster_box_all(self._los[sign_idx], lo_x, hi_x, lo_y, hi_y, self._los_x0, self._los_y0,
                              LOS_RESOLUTION_M)

    # -- the measurement ----------------------------------------------------------------
    def matching(self, command, sign_id: str | None) -> np.ndarray:
        """Indices of the signs that could have produced this payload (cached: asked at every sighting)."""
        key = (command, sign_id)
        if key not in self._matching:
            found = np.array([i for i, s in enumerate(self.signs)
                              if s.command == command and (sign_id is None or s.sign_id == sign_id)], dtype=np.int64)
            found.flags.writeable = False  # shared between callers
            self._matching[key] = found
        return self._matching[key]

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
        rel_yaw = wrap(self._sign_yaw[sign_idx] - poses[:, 2] - np.pi)  # relative to the reverse optical axis
        incidence = np.abs(wrap(rel_yaw - bearing))  # sign normal vs line of sight
        visible = (rng_ <= self.cfg.max_range_m) & (np.abs(bearing) <= self.half_fov) & (incidence <= self.readable)
        visible &= self.line_of_sight(sign_idx, poses[:, 0], poses[:, 1])
        return rng_, bearing, rel_yaw, visible

    def _cell_visibility(self, r, bearing, incidence, cell: tuple[float, float]) -> np.ndarray:
        """The share of a grid cell (size m, heading bin rad) around each centre that passes the gates.

        Gaussian approximation of how range, bearing and incidence spread over
        the cell. A grid filter needs it: at 0.1 m and 5 degrees a 0/1 test of
        the centre misjudges a sign near the edge of the view by up to half a
        bin, which shifts mode masses that a point-sampled filter does not shift.
        """
        from scipy.special import ndtr

        c, d = cell
        sd_r = c / math.sqrt(12.0)  # a uniform square cell, projected on a direction
        sd_dir = sd_r / np.maximum(r, 0.3)  # the line-of-sight direction across the cell
        sd_b = np.sqrt(sd_dir**2 + d * d / 12.0)  # ... and the heading across the bin
        return (ndtr((self.cfg.max_range_m - r) / sd_r)
                * (ndtr((self.half_fov - bearing) / sd_b) - ndtr((-self.half_fov - bearing) / sd_b))
                * ndtr((self.readable - incidence) / sd_dir))

    def per_sign_likelihood(self, poses: np.ndarray, z: Sighting, idx: np.ndarray,
                            inflate: tuple[float, float, float] = (0.0, 0.0, 0.0),
                            cell: tuple[float, float] | None = None) -> np.ndarray:
        """(N, S) visibility-gated Gaussian density of the sighting for each pose and candidate sign.

        ``inflate`` adds variances to (range, bearing, yaw) and ``cell`` (see
        ``_cell_visibility``) softens the visibility gates: a grid filter uses
        both to average the likelihood over its cells instead of sampling it
        at their centres.
        """
        out = np.zeros((len(poses), len(idx)))
        rows, cols, lik = self.pair_likelihoods(poses, z, idx, inflate, cell)
        out[rows, cols] = lik
        return out

    def pair_likelihoods(self, poses: np.ndarray, z: Sighting, idx: np.ndarray,
                         inflate: tuple[float, float, float] = (0.0, 0.0, 0.0),
                         cell: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose rows, positions in idx, likelihood) of the (pose, sign) pairs that pass the visibility gates.

        The sparse form of ``per_sign_likelihood`` (every other pair is 0), and
        the hot path of every filter, so it avoids work: signs out of range of
        the cloud's bounding box are skipped (a tracked cloud is compact); the
        gates are tested first, in the robot frame and without trigonometry
        per pair (forward u and left v of the sign; the field of view as
        |v| <= tan(half fov) u; the readable angle as a dot product with the
        sign's normal); the Gaussian terms follow for the pairs that pass, the
        bearing and yaw errors as one atan2 each of rotated vectors (the
        wrapped difference without a wrap).
        """
        return self._pairs(poses, z, idx, inflate, cell)[:3]

    def _pairs(self, poses, z, idx, inflate, cell):
        """pair_likelihoods, and whether the pairs are every pose with one sign, in order (rows = arange)."""
        none = (*_NO_PAIRS, False)
        if len(poses) == 0 or len(idx) == 0:
            return none
        soft = cell is not None
        reach = self.cfg.max_range_m + (cell[0] if soft else 0.0)
        # single precision for the geometry: ~10 um at 100 m, and numpy's float32 trigonometry is SIMD (~6x faster)
        x, y, t = np.ascontiguousarray(poses.T, dtype=np.float32)  # contiguous rows: strided ops cost 2x
        sx, sy_ = self._sign_xy32[idx, 0], self._sign_xy32[idx, 1]
        box = x.min(), x.max(), y.min(), y.max()
        gap_x = np.maximum(np.maximum(box[0] - sx, sx - box[1]), 0.0)
        gap_y = np.maximum(np.maximum(box[2] - sy_, sy_ - box[3]), 0.0)
        near = np.nonzero(gap_x * gap_x + gap_y * gap_y <= reach**2)[0]
        if len(near) == 0:
            return none
        signs = idx[near]
        cos_t, sin_t = np.cos(t), np.sin(t)
        dx = self._sign_xy32[signs, 0][None, :] - x[:, None]  # (N, K): robot to sign, map frame
        dy = self._sign_xy32[signs, 1][None, :] - y[:, None]
        d2 = dx * dx + dy * dy
        u = dx * cos_t[:, None] + dy * sin_t[:, None]  # forward
        v = dy * cos_t[:, None] - dx * sin_t[:, None]  # left
        w = -(dx * self._sign_normal32[signs, 0] + dy * self._sign_normal32[signs, 1])  # along the sign's normal
        if soft:
            gate = d2 <= reach * reach
        else:
            gate = ((d2 <= self.cfg.max_range_m**2) & (u > 0) & (np.abs(v) <= self._tan_half_fov * u)
                    & (w > 0) & (w * w >= self._cos_readable_sq * d2))
        k = len(signs)
        every_pair = k == 1 and gate.all()
        if every_pair:  # a tracked cloud facing its one sign: no gathers
            flat = _every_row(len(x))
        else:
            flat = np.flatnonzero(gate)  # 1-D gathers: several times cheaper than 2-D fancy indexing
        if len(flat) == 0:
            return none
        pi, kj = (flat, np.zeros(len(flat), np.int64)) if k == 1 else np.divmod(flat, k)
        s = signs[0] if k == 1 else signs[kj]
        if every_pair:
            d2, u, v, w, xs, ys = d2.ravel(), u.ravel(), v.ravel(), w.ravel(), x, y
        else:
            d2, u, v, w = (np.take(a, flat) for a in (d2, u, v, w))
            xs, ys = np.take(x, pi), np.take(y, pi)
        # a tracked cloud whose whole box sees its sign needs no look-up per particle
        vis = 1.0 if every_pair and self.sees_from_box(s, *box) else self.line_of_sight(s, xs, ys)
        r = np.sqrt(d2)
        if soft:
            cross = np.take(dx, flat) * self._sign_normal32[s, 1] - np.take(dy, flat) * self._sign_normal32[s, 0]
            incidence = np.arctan2(np.abs(cross), w)
            vis = np.where(vis, self._cell_visibility(r, np.arctan2(v, u), incidence, cell), 0.0)
        sr, sb, sy = self.sigmas(z, inflate)
        cb, sbz = math.cos(z.bearing_rad), math.sin(z.bearing_rad)
        bearing_error = np.arctan2(v * cb - u * sbz, u * cb + v * sbz)  # wrap(bearing - measured)
        e = ((r - float(z.range_m)) * (1.0 / sr)) ** 2 + (bearing_error * (1.0 / sb)) ** 2
        peak = 1.0 / (TWO_PI * sr * sb)
        if self.uses_yaw(z):
            peak /= math.sqrt(TWO_PI) * sy
            ct, st = (cos_t, sin_t) if every_pair else (np.take(cos_t, pi), np.take(sin_t, pi))

            measured = float(z.sign_yaw_rad)
            # wrap(rel_yaw - measured) with rel_yaw = sign_yaw - pi - t: the angle alpha - t, one atan2
            alpha = self._sign_yaw[signs] - np.pi - measured  # per sign, then per pair
            ca, sa = np.cos(alpha).astype(np.float32), np.sin(alpha).astype(np.float32)
            ca, sa = (ca[0], sa[0]) if k == 1 else (ca[kj], sa[kj])
            yaw_error = np.arctan2(sa * ct - ca * st, ca * ct + sa * st)
            if z.yaw_ambiguous:  # the planar pose flip: +yaw and -yaw equally likely
                flipped = wrap(yaw_error + np.float32(2.0 * measured))  # the error against -measured
                lik = 0.5 * (np.exp(-0.5 * (e + (yaw_error * (1.0 / sy)) ** 2))
                             + np.exp(-0.5 * (e + (flipped * (1.0 / sy)) ** 2)))
            else:
                lik = np.exp(-0.5 * (e + (yaw_error * (1.0 / sy)) ** 2))
        else:
            lik = np.exp(-0.5 * e)
        return pi, near[kj], peak * lik * vis, every_pair

    def likelihood(self, poses: np.ndarray, z: Sighting, idx: np.ndarray) -> np.ndarray:
        """p(z | pose) for (N, 3) poses: floor + sum over candidate signs."""
        rows, _, lik, every_pair = self._pairs(poses, z, idx, (0.0, 0.0, 0.0), None)
        if every_pair:  # one pair per pose, in order
            return self.floor(z) + lik
        return self.floor(z) + np.bincount(rows, lik, len(poses))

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
        which = idx[strata % len(idx)]  # stratified: equal share per candidate sign (and per yaw flip)
        # quasi-random noise, evenly spread within each (sign, flip) group: each group becomes a mode whose
        # mass later sightings judge on its cloud, and i.i.d. draws would leave that cloud off by chance;
        # the same points for every group (common random numbers), so that twin signs get congruent clouds
        u = grouped_uniform_points(n, 3, 2 * len(idx), rng, common=True)
        g = normal_from_uniform(u)
        r = np.abs(z.range_m + sr * g[:, 0])
        b = z.bearing_rad + sb * g[:, 1]
        if self.uses_yaw(z):
            flip = np.where((strata // len(idx)) % 2 == 0, 1.0, -1.0) if z.yaw_ambiguous else 1.0
            rel_yaw = flip * z.sign_yaw_rad + sy * g[:, 2]
            psi = self._sign_yaw[which] + b - rel_yaw
        else:
            psi = self._sign_yaw[which] + self.readable * (2 * u[:, 2] - 1)
        x = self._sign_xy[which, 0] + r * np.cos(psi)
        y = self._sign_xy[which, 1] + r * np.sin(psi)
        return np.stack([x, y, wrap(psi + np.pi - b)], 1)

    @staticmethod
    def proposal_strata(n: int, idx: np.ndarray) -> np.ndarray:
        """Which quasi-random point each of ``sample_poses``' n draws took: the same one in every (sign, flip) group.

        Draws of one stratum sit alike relative to their own signs; moving them
        with the same noise (``sample_motion``'s strata) keeps twin signs' clouds
        congruent, so that a sighting both explain alike weighs them alike.
        """
        return np.arange(n) // (2 * len(idx))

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
