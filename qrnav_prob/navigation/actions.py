"""What the navigator asks of a goal executor (Nav2 on the robot, the simulator's controller here)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DriveTo:
    """Drive through ``waypoints`` (map frame) and stop at the last one facing ``yaw``."""

    waypoints: tuple[tuple[float, float], ...]
    yaw: float
    node: str  # the node this leg arrives at
    heading: str  # the arrival heading


@dataclass(frozen=True)
class DriveForward:
    """Drive ahead up to ``distance_m`` (stopping short of obstacles): a relative move, no map goal.

    ``explore``: gathering evidence, so first turn to the most open direction
    and keep to the corridor's centre; otherwise (driving up to a sign just
    turned to) hold the current heading. ``around``: what blocks the lane is
    passed by the local planner's gap seeking (toward the point ``distance_m``
    ahead, on odometry), and a drive that stays blocked fails like a goal;
    otherwise the drive ends short of it.
    """

    distance_m: float
    explore: bool = True
    around: bool = False


def explore_direction(angles: np.ndarray, clearances: np.ndarray, min_open_m: float = 2.0) -> float:
    """Where DriveForward(explore=True) heads, relative to the robot, from a lidar fan.

    Ahead if it is nearly as open as the best forward direction; else the most
    open direction in the forward half-plane; back the way it came only when
    nothing ahead or sideways is open (a dead end). Always picking the most open
    direction overall made a robot shuttle along one corridor between its two
    ends, never seeing a new sign.
    """
    angles = np.asarray(angles, float)
    clearances = np.asarray(clearances, float)
    forward = np.abs(angles) <= math.pi / 2 + 1e-9
    ahead = clearances[int(np.argmin(np.abs(angles)))]
    best_forward = clearances[forward].max() if forward.any() else 0.0
    if ahead >= 0.8 * best_forward and ahead >= min_open_m:
        return 0.0
    if best_forward >= min_open_m:
        options = np.where(forward, clearances, -1.0)
        return float(angles[int(np.argmax(options))])
    return float(angles[int(np.argmax(clearances))])


@dataclass(frozen=True)
class Rotate:
    """Turn in place by ``angle_rad`` (positive = left) at ``speed_rad_s``, then hold still ``pause_s``."""

    angle_rad: float
    pause_s: float
    speed_rad_s: float = 1.57


@dataclass(frozen=True)
class Wait:
    seconds: float


@dataclass(frozen=True)
class Cancel:
    """Stop whatever goal is running."""


Action = DriveTo | DriveForward | Rotate | Wait | Cancel
