"""Which map signs the estimators believe a camera at a pose can read: range, field of view, readable angle, sight.

The estimators' own gates (their model of the camera, configured in
``SightingModelConfig``); the simulated camera has gates of its own (the
world never borrows these). Line of sight comes from the map index's
per-sign windows, so a test for thousands of poses is one look-up each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..angles import wrap
from ..mapmodel import MapModel

_NO_INDEX = np.zeros(0, np.int64)
_NO_INDEX.flags.writeable = False


@dataclass
class GatedPairs:
    """The (pose, sign) pairs that pass the gates, in the robot frame: what the likelihood's Gaussian terms need.

    ``rows``: pose index per pair; ``kj``: position among ``signs`` (the
    candidate signs near the cloud, map indices) per pair; ``sign``: the map
    sign per pair (a scalar when there is one candidate).
    Geometry: ``d2`` squared range, ``u`` forward, ``v`` left, ``w`` along the
    sign's normal, ``cos_t`` / ``sin_t`` of each pair's pose yaw; ``visible``
    the line-of-sight (and, for soft gates, the cell share) factor.
    """

    rows: np.ndarray
    kj: np.ndarray
    near: np.ndarray  # positions in the caller's idx of the candidate signs
    sign: np.ndarray | np.integer
    d2: np.ndarray
    u: np.ndarray
    v: np.ndarray
    w: np.ndarray
    cos_t: np.ndarray
    sin_t: np.ndarray
    visible: np.ndarray | float
    incidence: np.ndarray | None = None  # soft gates only: angle between the sign's normal and the line of sight


MAX_CACHED_SIGN_SETS = 4096  # gate arguments kept per set of candidate signs (a few dozen in a mission)


class SignVisibility:
    """The estimators' visibility model of the map's signs (vectorised over poses and signs)."""

    def __init__(self, model: MapModel, max_range_m: float, half_fov_rad: float, readable_rad: float):
        self.map = model
        self.max_range = float(max_range_m)
        self.half_fov = float(half_fov_rad)
        self.readable = float(readable_rad)
        self.signs = list(model.signs)
        self.sign_xy = np.array([[s.x, s.y] for s in self.signs]).reshape(-1, 2)
        self.sign_yaw = np.array([s.yaw for s in self.signs])
        self.sign_normal = np.stack([np.cos(self.sign_yaw), np.sin(self.sign_yaw)], 1).reshape(-1, 2)
        self._sign_xy32 = self.sign_xy.astype(np.float32)
        self._sign_normal32 = self.sign_normal.astype(np.float32)
        self._tan_half_fov = math.tan(self.half_fov)
        self._cos_readable_sq = math.cos(self.readable) ** 2
        self.los = model.index.line_of_sight(self.max_range)
        self._gate_args: dict[bytes, tuple] = {}

    def line_of_sight(self, sign_idx, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether sign sign_idx (one index, or one per point) is in line of sight from each point."""
        return self.los.sees(sign_idx, x, y)

    def sees_from_box(self, sign_idx: int, lo_x, hi_x, lo_y, hi_y) -> bool:
        """True when sign sign_idx is in line of sight from every point of the box (as line_of_sight says)."""
        return self.los.sees_from_box(sign_idx, lo_x, hi_x, lo_y, hi_y)

    def expected(self, poses: np.ndarray, idx: np.ndarray):
        """Predicted (range, bearing, sign yaw, visible) of signs idx from (N, 3) poses, each (N, S)."""
        shape = (len(poses), len(idx))
        pi, si = (a.ravel() for a in np.indices(shape))
        r, b, yaw, vis = self.expected_pairs(poses[pi], idx[si])
        return r.reshape(shape), b.reshape(shape), yaw.reshape(shape), vis.reshape(shape)

    def expected_pairs(self, poses: np.ndarray, sign_idx: np.ndarray):
        """Range, bearing, relative sign yaw and visibility for paired rows (pose k, sign k)."""
        dx = self.sign_xy[sign_idx, 0] - poses[:, 0]
        dy = self.sign_xy[sign_idx, 1] - poses[:, 1]
        rng_ = np.hypot(dx, dy)
        los_dir = np.arctan2(dy, dx)
        bearing = wrap(los_dir - poses[:, 2])
        rel_yaw = wrap(self.sign_yaw[sign_idx] - poses[:, 2] - np.pi)  # relative to the reverse optical axis
        incidence = np.abs(wrap(rel_yaw - bearing))  # sign normal vs line of sight
        visible = (rng_ <= self.max_range) & (np.abs(bearing) <= self.half_fov) & (incidence <= self.readable)
        visible &= self.line_of_sight(sign_idx, poses[:, 0], poses[:, 1])
        return rng_, bearing, rel_yaw, visible

    def near(self, x: np.ndarray, y: np.ndarray, idx: np.ndarray, reach: float) -> np.ndarray:
        """Positions in idx of the signs within reach of the bounding box of points (x, y)."""
        sx, sy = self._sign_xy32[idx, 0], self._sign_xy32[idx, 1]
        # (the squared gaps are float32 for float32 points, as numpy compares them: with reach**2 rounded to it)
        reach_sq = np.result_type(x.dtype, y.dtype, np.float32).type(reach**2)
        return kernels.signs_near_box(x, y, sx, sy, reach_sq)

    def gate_args(self, signs: np.ndarray) -> tuple:
        """The compiled gates' arguments after the poses (``kernels.gate_pairs``) for these signs (map indices).

        Kept per set of signs (a filter asks for the same few at every sighting of a sign), so the kernels only
        read them (writable arrays still: a read-only one is another type to numba, compiled once more)."""
        key = np.asarray(signs, np.int64).tobytes()
        found = self._gate_args.get(key)
        if found is None:
            if len(self._gate_args) >= MAX_CACHED_SIGN_SETS:
                self._gate_args.clear()
            ids = np.array(signs, np.int64)
            los = self.los
            parts = (self._sign_xy32[ids, 0], self._sign_xy32[ids, 1], self._sign_normal32[ids, 0],
                     self._sign_normal32[ids, 1], ids)
            found = self._gate_args[key] = (*parts, self.max_range**2, self._tan_half_fov, self._cos_readable_sq,
                                            los.x0, los.y0, los.resolution, los.width, los.height, los.origin_x,
                                            los.origin_y, los.size, los.windows)
        return found

    def gated_pairs(self, x: np.ndarray, y: np.ndarray, t: np.ndarray, idx: np.ndarray,
                    soft_reach: float | None = None) -> GatedPairs | None:
        """The (pose, sign idx) pairs that pass the gates, for float32 pose columns x, y, t; None when none do.

        The hot path of every filter, so it avoids work: signs out of range of
        the cloud's bounding box are skipped (a tracked cloud is compact); the
        gates are tested in the robot frame without trigonometry per pair
        (forward u and left v of the sign; the field of view as |v| <= tan(half
        fov) u; the readable angle as a dot product with the sign's normal), in
        one compiled pass (``kernels.gate_pairs``) with the line of sight.
        ``soft_reach``: only the range gate, out to that reach (a grid filter
        softens the other gates over its cells and wants their angles).
        """
        soft = soft_reach is not None
        near = self.near(x, y, idx, soft_reach if soft else self.max_range)
        if len(near) == 0:
            return None
        signs = idx[near]
        cos_t, sin_t = np.cos(t), np.sin(t)
        if not soft:  # the filters' hot path: one compiled pass over poses x signs
            rows, kj, d2, u, v, w, vis = kernels.gate_pairs(x, y, cos_t, sin_t, *self.gate_args(signs))
            if len(rows) == 0:
                return None
            s = signs[0] if len(signs) == 1 else signs[kj]
            return GatedPairs(rows, kj, near, s, d2, u, v, w, np.take(cos_t, rows), np.take(sin_t, rows), vis)
        dx = self._sign_xy32[signs, 0][None, :] - x[:, None]  # (N, K): robot to sign, map frame
        dy = self._sign_xy32[signs, 1][None, :] - y[:, None]
        d2 = dx * dx + dy * dy
        u = dx * cos_t[:, None] + dy * sin_t[:, None]  # forward
        v = dy * cos_t[:, None] - dx * sin_t[:, None]  # left
        w = -(dx * self._sign_normal32[signs, 0] + dy * self._sign_normal32[signs, 1])  # along the sign's normal
        flat = np.flatnonzero(d2 <= soft_reach * soft_reach)  # soft: the range gate only (the grid softens the rest)
        if len(flat) == 0:
            return None
        k = len(signs)
        pi, kj = (flat, np.zeros(len(flat), np.int64)) if k == 1 else np.divmod(flat, k)
        s = signs[0] if k == 1 else signs[kj]
        d2, u, v, w = (np.take(a, flat) for a in (d2, u, v, w))
        xs, ys = np.take(x, pi), np.take(y, pi)
        vis = self.line_of_sight(s, xs, ys)
        cross = np.take(dx, flat) * self._sign_normal32[s, 1] - np.take(dy, flat) * self._sign_normal32[s, 0]
        incidence = np.arctan2(np.abs(cross), w)
        return GatedPairs(pi, kj, near, s, d2, u, v, w, np.take(cos_t, pi), np.take(sin_t, pi), vis,
                          incidence)
