"""Ground-truth sighting generation: what the camera would read from a true pose.

Used by the simulator's analytic camera and by the estimator tests. The
visibility rule is the estimators' own (one model of the world), the noise is
drawn from ``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qrnav_prob.estimation.likelihood import SightingModel
from qrnav_prob.records import Sighting


@dataclass(frozen=True)
class SightingNoise:
    range_fraction: float = 0.01  # 1-sigma range error as a fraction of range
    bearing_rad: float = math.radians(0.3)
    sign_yaw_rad: float = math.radians(8.0)
    detection_probability: float = 1.0


def visible_signs(sensor: SightingModel, pose: np.ndarray) -> list[tuple[int, float, float, float]]:
    """(sign index, range, bearing, relative yaw) of every sign visible from pose."""
    idx = np.arange(len(sensor.signs))
    if len(idx) == 0:
        return []
    r, b, y, v = sensor.expected(np.asarray(pose, float)[None, :], idx)
    return [(int(i), float(r[0, i]), float(b[0, i]), float(y[0, i])) for i in idx if v[0, i]]


def sightings_from(sensor: SightingModel, pose: np.ndarray, rng: np.random.Generator,
                   noise: SightingNoise = SightingNoise(), stamp: float = 0.0) -> list[Sighting]:
    out = []
    for i, r, b, y in visible_signs(sensor, pose):
        if rng.random() > noise.detection_probability:
            continue
        sr = max(noise.range_fraction * r, 1e-3)
        yaw = y + noise.sign_yaw_rad * rng.standard_normal()
        out.append(Sighting(
            payload=sensor.signs[i].payload,
            range_m=abs(r + sr * rng.standard_normal()),
            bearing_rad=b + noise.bearing_rad * rng.standard_normal(),
            range_sigma_m=sr, bearing_sigma_rad=noise.bearing_rad,
            sign_yaw_rad=yaw, sign_yaw_sigma_rad=noise.sign_yaw_rad, yaw_ambiguous=True, stamp=stamp))
    return out
