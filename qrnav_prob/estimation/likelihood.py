"""The sighting likelihood every estimator uses: p(a sign read at range, bearing, sign yaw | pose).

The likelihood of reading a payload sums over every sign in the map with that
payload (the association is ambiguous when payloads repeat), each term gated
by the estimators' visibility model, plus a floor for misreads. Gaussian
terms in range, bearing and sign yaw, with the planar yaw flip when the
reading cannot tell it. The noise used is what the camera reports plus model
floors (map and model error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..angles import TWO_PI
from ..mapmodel import MapModel, Sign
from ..records import Sighting
from ..settings import Settings, param
from . import inverse_sensor
from .visibility import SignVisibility

MIN_PLACEMENT_RANGE_M = 0.3  # the placement's bearing noise stops growing closer than this (no sign is read nearer)
_NO_PAIRS = tuple(np.zeros(0, dtype) for dtype in (np.int64, np.int64, np.float64))
for _a in _NO_PAIRS:
    _a.flags.writeable = False


@dataclass(frozen=True)
class SightingModelConfig(Settings):
    """The estimators' camera and reading model. Noise floors inflate the reported noise (model and map error)."""

    max_range_m: float = param(4.0, "beyond this no sign is read", unit="m", lo=0.0, lo_open=True)
    half_fov_deg: float = param(34.5, "half the horizontal field of view", unit="deg", lo=0.0, hi=90.0,
                                lo_open=True, hi_open=True)
    readable_angle_deg: float = param(70.0, "largest angle between a sign's normal and the line of sight",
                                      unit="deg", lo=0.0, hi=90.0, lo_open=True, hi_open=True)
    range_sigma_floor_m: float = param(0.08, "range noise floor", unit="m", lo=0.0, lo_open=True)
    range_sigma_fraction: float = param(0.03, "range noise floor per metre of range", lo=0.0)
    bearing_sigma_floor_deg: float = param(2.0, "bearing noise floor", unit="deg", lo=0.0, lo_open=True)
    sign_yaw_sigma_floor_deg: float = param(12.0, "sign yaw noise floor", unit="deg", lo=0.0, lo_open=True)
    sign_position_sigma_m: float = param(0.05, "how far a printed sign may be from where the map puts it (1-sigma, "
                                               "the survey's error): range noise, and bearing noise of that over "
                                               "the range", unit="m", lo=0.0, hi=1.0)
    use_sign_yaw: bool = param(True, "use the sign's measured yaw")
    misread_probability: float = param(0.02, "mass of the uniform misread floor", lo=0.0, hi=1.0, lo_open=True,
                                       hi_open=True)
    sign_yaw_flip_probability: float = param(0.05, "a sign yaw the reader decided is the other planar solution this "
                                                   "often (IPPE's flip; the profile's measured share, with margin)",
                                             lo=0.0, hi=0.5)


class SightingModel:
    """Likelihood of a sighting for many poses at once, and the sensor proposal for relocalisation."""

    def __init__(self, model: MapModel, cfg: SightingModelConfig | None = None):
        cfg = cfg or SightingModelConfig()
        self.map = model
        self.cfg = cfg
        self.visibility = SignVisibility(model, cfg.max_range_m, math.radians(cfg.half_fov_deg),
                                         math.radians(cfg.readable_angle_deg))
        self.half_fov = self.visibility.half_fov
        self.readable = self.visibility.readable
        self.signs = self.visibility.signs
        self.sign_xy = self.visibility.sign_xy
        self.sign_yaw = self.visibility.sign_yaw
        self._index = {s.key: i for i, s in enumerate(self.signs)}
        self._matching: dict[tuple, np.ndarray] = {}
        self._last_density: tuple | None = None  # (sighting, signs, inflate, ``_density``'s answer)
        # density of a uniform misread over (range, bearing[, yaw]) space
        floor = cfg.misread_probability / (cfg.max_range_m * 2 * self.half_fov)
        self._floor_no_yaw = floor
        self._floor_yaw = floor / TWO_PI

    # -- what a payload can be ----------------------------------------------------------------
    def matching(self, command, sign_id: str | None) -> np.ndarray:
        """Indices of the signs that could have produced this payload (cached: asked at every sighting)."""
        key = (command, sign_id)
        if key not in self._matching:
            found = np.array([i for i, s in enumerate(self.signs)
                              if s.command == command and (sign_id is None or s.sign_id == sign_id)], dtype=np.int64)
            found.flags.writeable = False  # shared between callers
            self._matching[key] = found
        return self._matching[key]

    def sign_index(self, sign: Sign) -> int:
        return self._index[sign.key]

    # -- noise ----------------------------------------------------------------------------------
    def sigmas(self, z: Sighting, inflate: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[float, float, float]:
        """Range, bearing and sign-yaw sigmas: reported noise, model floors, plus optional extra variances."""
        c = self.cfg
        placed = c.sign_position_sigma_m**2  # where the sign is, as seen from the range read
        sr = math.sqrt(z.range_sigma_m**2 + (c.range_sigma_floor_m + c.range_sigma_fraction * z.range_m) ** 2
                       + placed + inflate[0])
        sb = math.sqrt(z.bearing_sigma_rad**2 + math.radians(c.bearing_sigma_floor_deg) ** 2
                       + placed / max(z.range_m, MIN_PLACEMENT_RANGE_M) ** 2 + inflate[1])
        sy = math.sqrt(z.sign_yaw_sigma_rad**2 + math.radians(c.sign_yaw_sigma_floor_deg) ** 2 + inflate[2])
        return sr, sb, sy

    def uses_yaw(self, z: Sighting) -> bool:
        return self.cfg.use_sign_yaw and z.sign_yaw_rad is not None

    def flip_weights(self, z: Sighting) -> tuple[float, float]:
        """(weight of the sign yaw as read, of its planar flip): 1/2 each when the reader could not tell, else
        the flip's measured share (a decided yaw is sometimes the wrong solution)."""
        if z.yaw_ambiguous:
            return 0.5, 0.5
        p = self.cfg.sign_yaw_flip_probability
        return 1.0 - p, p

    def peak_density(self, z: Sighting) -> float:
        """The likelihood of a perfectly predicted sighting: scales likelihoods to [0, ~1] across sightings."""
        sr, sb, sy = self.sigmas(z)
        peak = 1.0 / (TWO_PI * sr * sb)
        return peak / (math.sqrt(TWO_PI) * sy) if self.uses_yaw(z) else peak

    def floor(self, z: Sighting) -> float:
        return self._floor_yaw if self.uses_yaw(z) else self._floor_no_yaw

    # -- the likelihood ---------------------------------------------------------------------------
    def expected(self, poses: np.ndarray, idx: np.ndarray):
        """Predicted (range, bearing, sign yaw, visible) of signs idx from (N, 3) poses, each (N, S)."""
        return self.visibility.expected(poses, idx)

    def _cell_visibility(self, r, bearing, incidence, cell: tuple[float, float]) -> np.ndarray:
        """The share of a grid cell (size m, heading bin rad) around each centre that passes the gates.

        Gaussian approximation of how range, bearing and incidence spread over
        the cell. A grid filter needs it: at 0.1 m and 5 degrees a 0/1 test of
        the centre misjudges a sign near the edge of the view by up to half a
        bin, which shifts mode masses that a point-sampled filter does not shift.
        """
        from scipy.special import ndtr  # scipy.special: a slow import only the grid filter needs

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

        The sparse form of ``per_sign_likelihood`` (every other pair is 0).
        The Gaussian terms are computed for the pairs that pass the gates
        only, the bearing and yaw errors as one atan2 each of rotated vectors
        (the wrapped difference without a wrap).
        """
        if len(poses) == 0 or len(idx) == 0:
            return _NO_PAIRS
        # single precision for the geometry: ~10 um at 100 m, and numpy's float32 trigonometry is SIMD (~6x faster)
        x, y, t = np.ascontiguousarray(poses.T, dtype=np.float32)  # contiguous rows: strided ops cost 2x
        soft_reach = self.cfg.max_range_m + cell[0] if cell is not None else None
        g = self.visibility.gated_pairs(x, y, t, idx, soft_reach)
        if g is None:
            return _NO_PAIRS
        vis = g.visible
        if cell is not None:
            vis = np.where(vis, self._cell_visibility(np.sqrt(g.d2), np.arctan2(g.v, g.u), g.incidence, cell), 0.0)
        cos_a, sin_a, density, peak = self._density(z, idx[g.near], inflate)
        lik = kernels.sighting_terms(g.d2, g.u, g.v, g.cos_t, g.sin_t, g.kj, cos_a, sin_a, density)
        return g.rows, g.near[g.kj], lik * (peak * vis)

    def _density(self, z: Sighting, signs: np.ndarray, inflate: tuple[float, float, float] = (0.0, 0.0, 0.0)):
        """The compiled Gaussian terms' arguments (``kernels._sighting_errors``, ``kernels._straight_term``) for a
        sighting and candidate signs (map indices): per-sign cos / sin of sign yaw - pi - yaw read, the density
        vector, and the peak density. The last answer is kept: a sighting's filter update, its rivals' moments and
        its sign association ask for the same one (the kernels only read it)."""
        last = self._last_density
        if last is not None and last[0] is z and last[2] == inflate and np.array_equal(last[1], signs):
            return last[3]
        found = self._compute_density(z, signs, inflate)
        self._last_density = (z, np.array(signs), inflate, found)
        return found

    def _compute_density(self, z: Sighting, signs: np.ndarray, inflate: tuple[float, float, float]):
        sr, sb, sy = self.sigmas(z, inflate)
        peak = 1.0 / (TWO_PI * sr * sb)
        if self.uses_yaw(z):
            peak /= math.sqrt(TWO_PI) * sy
            measured = float(z.sign_yaw_rad)
            alpha = self.sign_yaw[signs] - np.pi - measured  # wrap(rel_yaw - measured) = wrap(alpha - pose yaw)
            straight, flipped = self.flip_weights(z)
            yaw = (1.0, 1.0 / sy, measured - float(z.flipped_yaw_rad), straight, flipped)
            cos_a, sin_a = np.cos(alpha), np.sin(alpha)
        else:
            yaw = (0.0, 0.0, 0.0, 1.0, 0.0)
            cos_a = sin_a = np.zeros(len(signs))
        density = np.array([float(z.range_m), 1.0 / sr, 1.0 / sb, math.cos(z.bearing_rad), math.sin(z.bearing_rad),
                            *yaw])
        return cos_a, sin_a, density, peak

    def likelihood(self, poses: np.ndarray, z: Sighting, idx: np.ndarray) -> np.ndarray:
        """p(z | pose) for (N, 3) poses: floor + sum over candidate signs (one compiled pass, no pair arrays)."""
        if len(poses) == 0 or len(idx) == 0:
            return np.full(len(poses), self.floor(z))
        x, y, t = np.ascontiguousarray(poses.T, dtype=np.float32)
        near = self.visibility.near(x, y, idx, self.cfg.max_range_m)
        if len(near) == 0:
            return np.full(len(poses), self.floor(z))
        signs = idx[near]
        cos_a, sin_a, density, peak = self._density(z, signs)
        return kernels.sighting_likelihood(x, y, np.cos(t), np.sin(t), *self.visibility.gate_args(signs), cos_a,
                                           sin_a, density, peak, self.floor(z))

    def responsibilities(self, poses: np.ndarray, weights: np.ndarray, z: Sighting, idx: np.ndarray,
                         centres: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Per candidate sign k of idx, sum_i w_i L_k(x_i) / (floor + sum_j L_j(x_i)), and the same sum over the x_i
        within ``radius`` of ``centres[k]``: the association of ``per_sign_likelihood``'s (N, S) array in one
        compiled pass, the same floats (``kernels.sign_responsibilities``)."""
        k = len(idx)
        if len(poses) == 0 or k == 0:
            return np.zeros(k), np.zeros(k)
        x, y, t = np.ascontiguousarray(poses.T, dtype=np.float32)
        near = self.visibility.near(x, y, idx, self.cfg.max_range_m)
        if len(near) == 0:  # no candidate in reach of the cloud: every responsibility is 0 (as likelihood's floor)
            return np.zeros(k), np.zeros(k)
        signs = idx[near]
        cos_a, sin_a, density, peak = self._density(z, signs)
        px, py = np.ascontiguousarray(poses[:, 0], float), np.ascontiguousarray(poses[:, 1], float)
        return kernels.sign_responsibilities(
            x, y, np.cos(t), np.sin(t), *self.visibility.gate_args(signs), cos_a, sin_a, density, peak,
            np.ascontiguousarray(near, np.int64), k, px, py, np.ascontiguousarray(weights, float), self.floor(z),
            np.ascontiguousarray(centres[:, 0], float), np.ascontiguousarray(centres[:, 1], float), float(radius))

    # -- the sensor proposal ----------------------------------------------------------------------
    def sample_poses(self, z: Sighting, idx: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        """n poses from the inverse sensor model: the poses the sighting implies for each candidate sign."""
        return inverse_sensor.sample_poses(self, z, idx, n, rng)

    def proposal_density(self, poses: np.ndarray, z: Sighting, idx: np.ndarray) -> np.ndarray:
        """q(x) of ``sample_poses`` at (N, 3) poses."""
        return inverse_sensor.proposal_density(self, poses, z, idx)

    proposal_strata = staticmethod(inverse_sensor.proposal_strata)
