"""Lidar scans as evidence: the likelihood field model (Probabilistic Robotics Table 6.3; AMCL's default).

A return's endpoint, put in the map frame by a pose hypothesis, should land on
a mapped wall: its likelihood is a Gaussian in the endpoint's distance to the
nearest wall, over a floor for what the map does not hold (people, boxes, an
open door, a wall the map has a few centimetres off). A corridor's scan fits
anywhere along it; where a wall ends or meets another it pins the pose along
the corridor too, which is what a wheel scale error takes away and what the
signs alone pin only once read up close. The beams of a scan are not
independent (one wall is many of them), so a scan's log-likelihood is tempered
to count as ``effective_beams`` beams. Beams without a return say nothing here.

The field is the map's: its free-space raster's distance to the nearest
non-free cell (or, inside a wall, to the nearest free one), clipped at
``max_distance_m`` and turned into a table of log-likelihoods once per map.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from .. import kernels
from ..freespace import FreeSpace, raster_flat_index
from ..records import Scan
from ..settings import Settings, param


@dataclass(frozen=True)
class ScanModelConfig(Settings):
    """The lidar as evidence for the belief (off: scans only steer the executor and the policy)."""

    enabled: bool = param(True, "weigh the belief by each scan's fit to the map's walls once a sign has been "
                                "read since the put-down (a global belief waits: a corridor's scan fits along "
                                "all of it)")
    beams: int = param(36, "returns used per scan, evenly spaced over those it has", lo=1, hi=1024)
    sigma_m: float = param(0.10, "spread of a return's endpoint about the mapped wall (map error, range noise "
                                 "and the lidar's offset from base_link together)", unit="m", lo=0.01, hi=1.0)
    clutter: float = param(0.15, "likelihood of a return far from every wall (people, furniture, a map's "
                                 "missing door), relative to one on a wall", lo=1e-4, hi=1.0)
    max_distance_m: float = param(0.6, "the field is clipped here: farther from a wall is clutter alike",
                                  unit="m", lo=0.05, hi=5.0)
    effective_beams: float = param(4.0, "a scan's log-likelihood counts as this many independent returns",
                                   lo=0.1, hi=1024.0)
    min_d: float = param(0.25, "fuse a scan only after this much travel since the last (AMCL's update_min_d)",
                         unit="m", lo=0.0)
    min_a: float = param(1.0, "... or this much rotation: turning on the spot, a 360 degree lidar sees the same "
                              "walls (at AMCL's 0.2 rad a discovery turn fused the same error a dozen times)",
                         unit="rad", lo=0.0)


class ScanModel:
    """Log-likelihoods of a scan at (N, 3) poses, from the map's field (built on first use)."""

    def __init__(self, free: FreeSpace, cfg: ScanModelConfig):
        self.free = free
        self.cfg = cfg
        self._table: np.ndarray | None = None

    @property
    def table(self) -> np.ndarray:
        """Per raster cell (flat), the log-likelihood of a return ending in it, 0 on a wall."""
        if self._table is None:
            cfg = self.cfg
            self._table = _shared_log_field(self.free, cfg.sigma_m, cfg.clutter, cfg.max_distance_m)
        return self._table

    def endpoints(self, scan: Scan) -> tuple[np.ndarray, np.ndarray]:
        """Up to ``beams`` returns of the scan, as points in the robot frame, evenly spaced over its returns."""
        px, py = scan.points
        if len(px) > self.cfg.beams:
            pick = _even_pick(len(px), self.cfg.beams)
            px, py = px[pick], py[pick]
        return px, py

    def log_likelihood(self, poses: np.ndarray, scan: Scan) -> np.ndarray:
        """(N,) tempered log-likelihood of the scan at each pose (0 for a scan with no return)."""
        px, py = self.endpoints(scan)
        if len(px) == 0 or len(poses) == 0:
            return np.zeros(len(poses))
        f = self.free
        p = np.asarray(poses, float)
        per_pose = kernels.scan_log_likelihood(np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
                                               np.ascontiguousarray(p[:, 2]), px, py, self.table, f.x_min,
                                               f.y_min, 1.0 / f.resolution, f.width, f.height)
        return per_pose * (self.cfg.effective_beams / len(px))


@functools.lru_cache(maxsize=64)
def _even_pick(n: int, beams: int) -> np.ndarray:
    """``beams`` indices evenly spaced over 0..n-1 (read-only; cached, as a scan's count of returns takes a few
    dozen values)."""
    pick = np.linspace(0, n - 1, beams).round().astype(np.int64)
    pick.flags.writeable = False
    return pick


def endpoint_cells(free: FreeSpace, poses: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """(N, B) flat raster cells of the returns' endpoints at each pose: the kernel's look-ups, in numpy."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    ex = poses[:, 0, None] + c * px - s * py
    ey = poses[:, 1, None] + s * px + c * py
    return raster_flat_index(ex, ey, free.x_min, free.y_min, free.resolution, free.width, free.height)


@functools.lru_cache(maxsize=8)
def _shared_log_field(free: FreeSpace, sigma_m: float, clutter: float, max_distance_m: float) -> np.ndarray:
    """``log_field`` once per map and setting, read-only: every estimator of a simulator process (one per trial)
    looks up the same table."""
    table = log_field(free, ScanModelConfig(sigma_m=sigma_m, clutter=clutter, max_distance_m=max_distance_m))
    table.flags.writeable = False
    return table


def log_field(free: FreeSpace, cfg: ScanModelConfig) -> np.ndarray:
    """The flat table of log p(return ending in this cell) - log p(return on a wall), float32."""
    raster = free.raster.astype(np.uint8)
    inside = cv2.distanceTransform(raster, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)  # free cell: cells to a wall
    outside = cv2.distanceTransform(1 - raster, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)  # wall cell: to free space
    # a wall's surface lies between its cell and the free one beside it: half a cell from either centre
    dist = (np.where(free.raster, inside, outside) - 0.5).clip(0.0) * free.resolution
    dist = np.minimum(dist, cfg.max_distance_m)
    hit = np.exp(-0.5 * (dist / cfg.sigma_m) ** 2)
    table = np.log(hit + cfg.clutter) - math.log(1.0 + cfg.clutter)
    return table.ravel().astype(np.float32)
