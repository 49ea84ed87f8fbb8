"""The simulated lidar: the building's walls as they are, not as the map has them, and a real sensor's errors.

The estimators weigh scans against the map's walls (``estimation.scan_model``);
the world's lidar must not see those same walls, or the two would agree by
construction. Here the walls are the map's corridors with every corner moved
by ``wall_sigma_m`` (drawn once per trial: a scanned map is a few centimetres
off the building, and its walls are not quite straight where it joined
scans), rasterised at half the map's cell; the ranges carry the RPLIDAR A1's
range noise (a base plus a share of the range) and a share of beams return
nothing (dark or glossy surfaces, glass). Obstacles come from the world.
"""

from __future__ import annotations

import numpy as np

from qrnav_prob.freespace import Corridor, FreeSpace

from . import kernels


def surveyed_walls(free: FreeSpace, sigma_m: float, rng: np.random.Generator) -> FreeSpace:
    """The building's free space: each corridor polygon's corners off the map's by N(0, sigma_m) in x and y,
    at half the map's resolution. The same corners give the same (shared, read-only) raster: a trial's runs,
    ours and the original's, draw the same building, and its raster and ray skips take ~20 ms to build."""
    corridors = [Corridor(c.name, c.polygon + rng.normal(0.0, sigma_m, c.polygon.shape)) for c in free.corridors]
    key = (free.resolution / 2, tuple((c.name, c.polygon.shape, c.polygon.tobytes()) for c in corridors))
    walls = _RECENT_WALLS.get(key)
    if walls is None:
        walls = FreeSpace(corridors, resolution_m=free.resolution / 2)
        walls.raster.flags.writeable = False
        if len(_RECENT_WALLS) >= RECENT_WALLS:
            del _RECENT_WALLS[next(iter(_RECENT_WALLS))]
        _RECENT_WALLS[key] = walls
    return walls


RECENT_WALLS = 2  # buildings kept (per process): a trial's runs come one after the other
_RECENT_WALLS: dict = {}


def noisy_ranges(ranges: np.ndarray, max_range_m: float, sigma_m: float, sigma_share: float, dropout: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Ranges with Gaussian noise (sigma_m + sigma_share * range) and ``dropout`` of the beams unread (NaN);
    beyond max_range_m (or no return) stays inf."""
    r = np.ascontiguousarray(ranges, float)
    normals = rng.standard_normal(len(r))
    return kernels.lidar_noise(r, float(max_range_m), float(sigma_m), float(sigma_share), float(dropout), normals,
                               rng.random(len(r)))
