"""The original system's discovery routine, as a cancellable sequence of rotation goals.

Wait 1 s; 22.5 deg left, pause 1.5 s; 22.5 deg left, pause 1.5 s; 67.5 deg
right, pause 1.5 s; 22.5 deg right, pause 1.5 s; 45 deg left (back to the
start heading), pause 0.5 s. Rotation speed 1.57 rad/s.
"""

from __future__ import annotations

import math

from .actions import Rotate, Wait

DISCOVERY_SPEED_RAD_S = 1.57


def discovery_sequence(speed_rad_s: float = DISCOVERY_SPEED_RAD_S) -> list[Wait | Rotate]:
    d = math.radians
    return [
        Wait(1.0),
        Rotate(d(22.5), 1.5, speed_rad_s),
        Rotate(d(22.5), 1.5, speed_rad_s),
        Rotate(-d(67.5), 1.5, speed_rad_s),
        Rotate(-d(22.5), 1.5, speed_rad_s),
        Rotate(d(45.0), 0.5, speed_rad_s),
    ]
