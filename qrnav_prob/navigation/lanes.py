"""What the lidar says about a drive the evidence policy considers: how far its lane is open, and whether what
blocks it is an obstacle to drive around (the executor's ``DriveForward(around=True)``) rather than a wall."""

from __future__ import annotations

import math

import numpy as np

from ..freespace import FreeSpace
from ..records import Scan
from .executor import ExecutorConfig

SCAN_MARGIN_M = 0.5  # a drive stops this short of what the lidar sees ahead
LANE_MARGIN_M = 0.05  # the lane a drive is planned in is this much wider each side than the executor's: what
# stops the executor's drive must already bar the candidate (a drive it ends at once would be chosen again)
GAP_OFFSETS_RAD = np.array([0.2, -0.2, 0.35, -0.35, 0.5, -0.5])  # where the lidar looks for a way past a block
GAP_BEYOND_M = 1.0  # ... a way past is open this much farther than the block
OBSTACLE_WIDTH_M = 0.8  # what a drive goes around is at most this wide (a person, a bin, a post)
MATCH_FAN_RAD = np.linspace(-1.0, 1.0, 41)  # the beams about a drive that the map must explain
MATCH_SHARE = 0.8  # ... this share of those beside the obstacle, each within the tolerance below


class DriveLane:
    """The lane of a drive after a turn, as the latest scan sees it (robot frame)."""

    def __init__(self, free: FreeSpace, lane_half_width_m: float | None = None):
        """``lane_half_width_m``: half the lane the executor's drives sweep (the default executor's when None)."""
        lane = ExecutorConfig().lane_half_width_m if lane_half_width_m is None else lane_half_width_m
        self.free = free
        self.band_m = lane + LANE_MARGIN_M

    def limit(self, scan: Scan | None, turn: float) -> float:
        """How far the lidar says the robot can drive after this turn (no limit without a scan)."""
        if scan is None:
            return math.inf
        return float(scan.free_along(turn, self.band_m)[0]) - SCAN_MARGIN_M

    def obstacle_ahead(self, scan: Scan | None, turn: float, mode: tuple[float, float, float] | None) -> bool:
        """What blocks the lane after this turn is an obstacle to drive around: the lidar sees a way past it (a
        direction beside it open farther), and the map seen from the heaviest hypothesis (``mode``: its mean
        pose) explains the scan about the drive but for one object no wider than OBSTACLE_WIDTH_M (else the
        hypothesis is wrong or the block is a wall, and a drive around it would only fail)."""
        if scan is None or mode is None:
            return False
        band = self.band_m
        block = float(scan.free_along(turn, band)[0])
        if block >= scan.max_range_m or block < 0.3:
            return False
        if not (scan.free_along(turn + GAP_OFFSETS_RAD, band) >= block + GAP_BEYOND_M).any():
            return False
        x, y, yaw = mode
        rel = turn + MATCH_FAN_RAD
        seen = np.minimum(scan.clearances(rel, float(MATCH_FAN_RAD[1] - MATCH_FAN_RAD[0]) / 2), scan.max_range_m)
        mapped = self.free.clearances(x, y, yaw + rel, scan.max_range_m)
        tolerance = np.maximum(0.3, 0.2 * mapped)
        shorter = seen < mapped - tolerance
        width = math.atan2(OBSTACLE_WIDTH_M / 2, block)
        beside = np.abs(MATCH_FAN_RAD) > width
        if shorter[~beside].sum() == 0 or not beside.any():
            return False  # the map has the block too: a wall, not an obstacle
        agree = np.abs(seen - mapped) <= tolerance
        return bool(agree[beside].mean() >= MATCH_SHARE)
