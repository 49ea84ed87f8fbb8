"""One camera frame to sightings: the reader's detections, each turned into range, bearing and sign yaw.

The camera node, the simulator's rendered camera and ``qrnav bench robot`` all run this: the same reader on
the same frames gives the same sightings.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..profiles.camera import CameraIntrinsics
from ..records import Sighting
from .decode import Detection, SignReader
from .geometry import NoiseModel, sighting_from_corners


@dataclass
class FrameReading:
    detections: list[Detection]
    sightings: list[Sighting]
    payloads: list[str]  # every decoded text (signs or not), for the command debouncer


class FrameReader:
    """``opencv_threads``: OpenCV's thread count for this process (a process-wide setting; 0: one per core; None:
    left as it is). The robot's budget is CPU, not latency: see ``CameraConfig.reader_threads``."""

    def __init__(self, hfov_deg: float, sign_size_m: float, noise: NoiseModel | None = None,
                 reader: SignReader | None = None, opencv_threads: int | None = None):
        if opencv_threads is not None:
            cv2.setNumThreads(opencv_threads if opencv_threads > 0 else -1)  # OpenCV: < 0 is its default
        self.hfov_deg = hfov_deg
        self.sign_size_m = sign_size_m
        self.noise = noise or NoiseModel()
        self.reader = reader or SignReader()
        self._intrinsics: dict[tuple[int, int], CameraIntrinsics] = {}

    def intrinsics(self, width: int, height: int) -> CameraIntrinsics:
        """The camera at this frame size (the field of view is the profile's, whatever the size)."""
        key = (width, height)
        if key not in self._intrinsics:
            self._intrinsics[key] = CameraIntrinsics(width, height, self.hfov_deg)
        return self._intrinsics[key]

    def read(self, frame: np.ndarray, stamp: float) -> FrameReading:
        found = self.reader.decode(frame)
        h, w = frame.shape[:2]
        k = self.intrinsics(w, h)
        sightings = []
        for det in found:
            z = sighting_from_corners(det.text, det.corners, k, self.sign_size_m, self.noise, stamp=stamp)
            if z is not None:
                sightings.append(z)
        return FrameReading(found, sightings, [d.text for d in found])
