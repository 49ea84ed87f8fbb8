"""What is derived from a map once and shared by every model of it: line-of-sight windows, state masses.

A ``MapIndex`` belongs to one ``MapModel`` (``model.index``) and builds each
table the first time it is asked for, so that the filters, the navigator's
policy and the benchmarks of one process share them. Nothing here is hung on
the map under a magic key: each table has a method and a cache of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .freespace import raster_flat_index

LOS_RESOLUTION_M = 0.1  # line-of-sight cells: a tenth of a metre is far finer than a sign's readable range
LOS_STEP_M = 0.05  # ray samples of the line-of-sight test (walls are at least one 0.05 m free-space cell)
LOS_SIGN_STANDOFF_M = 0.05  # rays stop this short of the sign, so that a sign flush with a wall still counts


@dataclass(frozen=True)
class SignLineOfSight:
    """Per sign, the cells (LOS_RESOLUTION_M) within range whose centre sees the sign's centre through free space.

    Stored as one square window per sign around it (sign count x window^2,
    not sign count x the whole map), aligned to one global grid whose origin
    is the free space's corner; a point maps to its global cell first, then
    to the window, so every cell answers as a whole-map raster would. Cells
    outside a window are beyond the range the window was built for: False.
    """

    x0: float
    y0: float
    resolution: float
    width: int  # global grid, cells
    height: int
    origin_x: np.ndarray  # (S,) window's first global column per sign
    origin_y: np.ndarray  # (S,) ... row
    size: int  # window side, cells
    windows: np.ndarray  # (S, size, size) bool; the outer ring is False

    def sees(self, sign_idx, x, y) -> np.ndarray:
        """Whether sign sign_idx (one index, or one per point) is in line of sight from each point."""
        flat = raster_flat_index(x, y, self.x0, self.y0, self.resolution, self.width, self.height)
        iy, ix = np.divmod(flat, self.width)
        lx = ix - self.origin_x[sign_idx]
        ly = iy - self.origin_y[sign_idx]
        n = self.size
        inside = (lx >= 0) & (lx < n) & (ly >= 0) & (ly < n)
        local = np.where(inside, ly * n + lx, 0)  # cell 0 is on the False ring
        return np.take(self.windows.reshape(len(self.windows), -1)[sign_idx], local) if np.ndim(sign_idx) == 0 \
            else np.take(self.windows.ravel(), local + np.asarray(sign_idx) * (n * n))

    def sees_point(self, sign_idx: int, x: float, y: float) -> bool:
        """``sees`` for one point in plain Python (the per-particle loop baseline of the benchmark)."""
        ix = min(max(int((x - self.x0) // self.resolution), 0), self.width - 1)
        iy = min(max(int((y - self.y0) // self.resolution), 0), self.height - 1)
        lx, ly = ix - int(self.origin_x[sign_idx]), iy - int(self.origin_y[sign_idx])
        return 0 <= lx < self.size and 0 <= ly < self.size and bool(self.windows[sign_idx, ly, lx])

    def sees_from_box(self, sign_idx: int, lo_x, hi_x, lo_y, hi_y) -> bool:
        """True when the sign is in line of sight from every point of the box (as ``sees`` says)."""
        flat = raster_flat_index(np.array([lo_x, hi_x]), np.array([lo_y, hi_y]), self.x0, self.y0, self.resolution,
                                 self.width, self.height)
        iy, ix = np.divmod(flat, self.width)
        if ix[1] < ix[0] or iy[1] < iy[0]:  # not a box (lo > hi): an empty window would say True
            return False
        ox, oy, n = int(self.origin_x[sign_idx]), int(self.origin_y[sign_idx]), self.size
        if ix[0] < ox or iy[0] < oy or ix[1] >= ox + n or iy[1] >= oy + n:
            return False
        return bool(self.windows[sign_idx, iy[0] - oy:iy[1] - oy + 1, ix[0] - ox:ix[1] - ox + 1].all())


class MapIndex:
    """The derived tables of one map, each built on first use."""

    def __init__(self, model):
        self._model = model
        self._line_of_sight: dict[float, SignLineOfSight] = {}
        self._uniform: tuple[np.ndarray, np.ndarray] | None = None

    def line_of_sight(self, max_range_m: float) -> SignLineOfSight:
        """Line-of-sight windows for signs seen from up to ``max_range_m``."""
        key = float(max_range_m)
        if key not in self._line_of_sight:
            self._line_of_sight[key] = _build_line_of_sight(self._model, key)
        return self._line_of_sight[key]

    def uniform_state_mass(self) -> tuple[np.ndarray, np.ndarray]:
        """(distribution over states, centroid pose) of a pose uniform over free space and heading."""
        if self._uniform is None:
            m = self._model
            pts = m.free.sample(20000, np.random.default_rng(0))
            yaw = np.random.default_rng(1).uniform(-math.pi, math.pi, len(pts))
            s = m.state_index(pts[:, 0], pts[:, 1], yaw)
            counts = np.bincount(s[s >= 0], minlength=m.n_states).astype(float)
            self._uniform = (counts / counts.sum(), np.array([pts[:, 0].mean(), pts[:, 1].mean(), 0.0]))
        dist, centroid = self._uniform
        return dist.copy(), centroid.copy()


def _build_line_of_sight(model, max_range_m: float) -> SignLineOfSight:
    free = model.free
    res = LOS_RESOLUTION_M
    width = int(math.ceil((free.x_max - free.x_min) / res))
    height = int(math.ceil((free.y_max - free.y_min) / res))
    reach_cells = int(math.ceil(max_range_m / res)) + 2  # every cell whose centre is within range + one cell
    size = 2 * reach_cells + 3  # the sign's cell, the reach either side, a False ring
    signs = model.signs
    origin_x = np.zeros(len(signs), np.int64)
    origin_y = np.zeros(len(signs), np.int64)
    windows = np.zeros((len(signs), size, size), bool)
    x0, y0 = float(free.x_min), float(free.y_min)  # Python floats keep float32 queries float32
    for i, s in enumerate(signs):
        cx, cy = int(math.floor((s.x - x0) / res)), int(math.floor((s.y - y0) / res))
        ox, oy = cx - reach_cells - 1, cy - reach_cells - 1
        origin_x[i], origin_y[i] = ox, oy
        lx, ly = np.meshgrid(np.arange(1, size - 1), np.arange(1, size - 1))
        gx, gy = lx + ox, ly + oy  # global cells of the window's inner part
        ok = (gx >= 0) & (gx < width) & (gy >= 0) & (gy < height)
        px, py = x0 + (gx + 0.5) * res, y0 + (gy + 0.5) * res
        near = ok & (np.hypot(px - s.x, py - s.y) <= max_range_m + res) & free.contains(px, py)
        jy, jx = np.nonzero(near)
        pts = np.stack([px[jy, jx], py[jy, jx]], 1)
        to_pts = pts - [s.x, s.y]
        end = np.array([s.x, s.y]) + LOS_SIGN_STANDOFF_M * to_pts / np.maximum(
            np.linalg.norm(to_pts, axis=1, keepdims=True), 1e-9)
        windows[i, ly[jy, jx], lx[jy, jx]] = free.segment_clear(pts, end, step_m=LOS_STEP_M)
    return SignLineOfSight(x0, y0, res, width, height, origin_x, origin_y, size, windows)
