"""Pinhole camera intrinsics (defaults: the OAK-D RGB stream the TurtleBot4 publishes)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import require


@dataclass(frozen=True)
class CameraIntrinsics:
    width: int = 640
    height: int = 480
    hfov_deg: float = 69.0  # OAK-D RGB, horizontal

    def __post_init__(self):
        require("camera", "width", self.width, self.width >= 32, "must be >= 32 px")
        require("camera", "height", self.height, self.height >= 32, "must be >= 32 px")
        require("camera", "hfov_deg", self.hfov_deg, 10 < self.hfov_deg < 170, "must be in (10, 170)")

    @property
    def fx(self) -> float:
        return (self.width / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def matrix(self) -> np.ndarray:
        f = self.fx
        return np.array([[f, 0, self.width / 2], [0, f, self.height / 2], [0, 0, 1]], float)


OAKD_RGB = CameraIntrinsics()
OAKD_PREVIEW = CameraIntrinsics(250, 250, 69.0)  # the preview stream the original system used
