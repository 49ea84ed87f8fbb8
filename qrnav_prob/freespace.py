"""Corridor free space as a union of polygons, rasterised for vectorised look-ups.

The polygons in the map file are the truth; the raster (default 5 cm) makes
"is this pose in free space", "sample a free pose" and "is there a wall between
these two points" cheap numpy indexing for thousands of particles at once.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from . import kernels


@dataclass(frozen=True)
class Corridor:
    """One free-space polygon (metres, map frame), counter- or clockwise."""

    name: str
    polygon: np.ndarray  # (K, 2)


def raster_flat_index(x, y, x0: float, y0: float, resolution: float, width: int, height: int) -> np.ndarray:
    """Index into a (height, width) raster's ravel() for arrays of points, clamped onto the raster.

    The filters' and the lidar's look-up: one flat take instead of 2-D fancy
    indexing, and no inside mask: a point off the raster (NaN too: fmax/fmin
    drop it for 0) lands on a border cell, and every raster looked up this way
    (free space, labels, line of sight) keeps its border outside (FreeSpace's
    margin of non-free cells), so that cell answers "outside".
    """
    fx = np.fmin(np.fmax((x - x0) * (1.0 / resolution), 0.0), width - 0.5)
    fy = np.fmin(np.fmax((y - y0) * (1.0 / resolution), 0.0), height - 0.5)
    return fy.astype(np.int64) * width + fx.astype(np.int64)  # truncation is floor for these non-negatives


class FreeSpace:
    def __init__(self, corridors: list[Corridor], resolution_m: float = 0.05, margin_m: float = 1.0):
        if margin_m < 2 * resolution_m:  # raster_flat_index relies on a border of non-free cells
            raise ValueError(f"free space margin {margin_m} m must be at least two cells ({2 * resolution_m} m)")
        self.corridors = list(corridors)
        self.resolution = float(resolution_m)
        pts = np.concatenate([c.polygon for c in corridors])
        self.x_min, self.y_min = pts.min(0) - margin_m
        self.x_max, self.y_max = pts.max(0) + margin_m
        self.width = int(np.ceil((self.x_max - self.x_min) / self.resolution))
        self.height = int(np.ceil((self.y_max - self.y_min) / self.resolution))
        raster = np.zeros((self.height, self.width), np.uint8)
        for c in corridors:
            cells = np.round((c.polygon - [self.x_min, self.y_min]) / self.resolution - 0.5).astype(np.int32)
            cv2.fillPoly(raster, [cells.reshape(-1, 1, 2)], 1)
        self.raster = raster.astype(bool)  # raster[row=iy, col=ix]
        self._raster_flat = self.raster.ravel()
        self.area_m2 = float(np.count_nonzero(self.raster)) * self.resolution**2

    @functools.cached_property
    def _free_cells(self) -> np.ndarray:
        """(K, 2) column and row of every free cell, row-major (``sample``'s; built on first use: a simulated
        lidar's raster, built per trial, never samples)."""
        iy, ix = np.nonzero(self.raster)
        return np.stack([ix, iy], 1)

    # -- indexing ----------------------------------------------------------------
    def flat_index(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Index into raster.ravel() for arrays of points; off the raster and NaN land on its (non-free) border."""
        return raster_flat_index(x, y, self.x_min, self.y_min, self.resolution, self.width, self.height)

    def cell_centres(self, ix: np.ndarray, iy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.x_min + (ix + 0.5) * self.resolution, self.y_min + (iy + 0.5) * self.resolution

    @property
    def raster_flat(self) -> np.ndarray:
        """The raster's ravel(), for compiled kernels that look points up as ``contains`` does."""
        return self._raster_flat

    def contains(self, x, y) -> np.ndarray:
        """Boolean array: which points lie in free space (NaN counts as outside)."""
        return np.take(self._raster_flat, self.flat_index(np.asarray(x, float), np.asarray(y, float)))

    def contains_all(self, x, y) -> bool:
        """Whether every point is in free space (as contains() says), in one compiled pass: the filters ask it of
        their whole cloud after each move, and the answer is nearly always yes."""
        return kernels.count_outside(self._raster_flat, self.width, self.height, self.x_min, self.y_min,
                                     1.0 / self.resolution, x, y) == 0

    def contains_point(self, x: float, y: float) -> bool:
        """contains() for one finite point, in plain Python (the simulator asks this every step)."""
        ix, iy = math.floor((x - self.x_min) / self.resolution), math.floor((y - self.y_min) / self.resolution)
        return bool(0 <= ix < self.width and 0 <= iy < self.height and self.raster[iy, ix])

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n points uniform over free space, (n, 2)."""
        pick = self._free_cells[rng.integers(0, len(self._free_cells), n)]
        jitter = rng.random((n, 2))
        return np.stack(
            [self.x_min + (pick[:, 0] + jitter[:, 0]) * self.resolution,
             self.y_min + (pick[:, 1] + jitter[:, 1]) * self.resolution], 1)

    def segment_clear(self, a: np.ndarray, b: np.ndarray, step_m: float | None = None) -> np.ndarray:
        """For (N,2) start and end points, True where every point of the segment is free (sampled every
        ``step_m`` or finer: the longest segment sets the count for all)."""
        a = np.atleast_2d(np.asarray(a, float))
        b = np.atleast_2d(np.asarray(b, float))
        step = step_m or self.resolution
        length = np.linalg.norm(b - a, axis=1)
        finite = np.isfinite(length)  # a segment with a NaN or infinite end is not clear
        k = int(np.ceil(np.max(length[finite], initial=0.0) / step)) + 1
        clear = kernels.segments_clear(self._raster_flat, self.width, self.height, self.x_min, self.y_min,
                                       self.resolution, a[:, 0].copy(), a[:, 1].copy(), b[:, 0].copy(),
                                       b[:, 1].copy(), max(k, 2))
        return clear & finite

    def clearance(self, x: float, y: float, direction_rad: float, max_m: float = 5.0) -> float:
        """Free distance from (x, y) along a direction, up to max_m."""
        return float(self.clearances(x, y, np.array([direction_rad]), max_m)[0])

    def clearances(self, x: float, y: float, directions_rad: np.ndarray, max_m: float = 5.0) -> np.ndarray:
        """Free distance from (x, y) along each direction (a lidar fan in one call), up to max_m: sampled one
        cell apart (walls are at least a cell thick)."""
        a = np.ascontiguousarray(np.atleast_1d(np.asarray(directions_rad, float)))
        return kernels.ray_clearances(self.ray_skips, self.width, self.height, self.x_min, self.y_min,
                                      self.resolution, float(x), float(y), a, float(max_m))

    @functools.cached_property
    def ray_skips(self) -> np.ndarray:
        """Per cell (flat, one byte), 0 where it is not free, else how many samples one cell apart a ray may move
        on from a point in it, every sample in between free: a point in a cell at chessboard distance D from every
        non-free cell is at least (D - 1) cells from each (two squares whose centres are D apart along an axis), so
        the D - 2 samples after it are free (at least 1, at most 255). Built on first use (~12 ms the simulated
        lidar's 2.2 M-cell DIEM raster, once per trial; framed by one non-free cell, so that off the raster counts
        as not free)."""
        framed = cv2.copyMakeBorder(self.raster.view(np.uint8), 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
        return kernels.ray_skips(cv2.distanceTransform(framed, cv2.DIST_C, 3))  # (chessboard: exact)
