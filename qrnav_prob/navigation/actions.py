"""What the navigator asks of a goal executor (Nav2 on the robot, the simulator's controller here)."""

from __future__ import annotations

from dataclasses import dataclass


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
    turned to) hold the current heading.
    """

    distance_m: float
    explore: bool = True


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
