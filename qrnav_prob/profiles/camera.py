"""Camera profiles: what a camera stream looks like to the reader (pixels, field of view, rate, blur, latency).

One YAML file per profile in ``profiles/data/camera`` (``qrnav camera-profiles`` lists them). The profile
recommended for the robot is ``tb4-720p``: the OAK-D Pro's colour stream as the stock TurtleBot4 config
publishes it. ``tb4-preview`` is the stock 250x250 preview, which DepthAI crops square from the 16:9 stream
(``i_keep_preview_aspect_ratio: true``), so its horizontal field of view is the 16:9 stream's vertical one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..config import require, suggest
from ..defaults import camera_profile_names
from ..errors import ConfigError
from ..settings import Settings, param, read_settings_file


@dataclass(frozen=True)
class CameraIntrinsics:
    """A pinhole camera with square pixels and the principal point at the image centre."""

    width: int = 640
    height: int = 480
    hfov_deg: float = 69.0

    def __post_init__(self):
        require("camera", "width", self.width, self.width >= 32, "must be >= 32 px")
        require("camera", "height", self.height, self.height >= 32, "must be >= 32 px")
        require("camera", "hfov_deg", self.hfov_deg, 10 < self.hfov_deg < 170, "must be in (10, 170)")

    @property
    def fx(self) -> float:
        return (self.width / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def vfov_deg(self) -> float:
        return math.degrees(2 * math.atan((self.height / 2) / self.fx))

    @property
    def matrix(self) -> np.ndarray:
        f = self.fx
        return np.array([[f, 0, self.width / 2], [0, f, self.height / 2], [0, 0, 1]], float)

    def scaled_to(self, width: int, height: int) -> CameraIntrinsics:
        """The same optics seen at another size (a frame resized to width x height; hfov kept)."""
        return CameraIntrinsics(width, height, self.hfov_deg)


@dataclass(frozen=True)
class CameraProfile(Settings):
    name: str = param("tb4-720p", "profile name")
    description: str = param("TurtleBot4 OAK-D Pro colour stream", "what the profile is, and its source")
    width: int = param(1280, "frame width", unit="px", lo=32, hi=8192)
    height: int = param(720, "frame height", unit="px", lo=32, hi=8192)
    hfov_deg: float = param(66.0, "horizontal field of view", unit="deg", lo=10.0, hi=170.0, lo_open=True,
                            hi_open=True)
    fps: float = param(30.0, "frames the camera publishes per second", unit="Hz", lo=0.0, hi=240.0, lo_open=True)
    process_hz: float = param(15.0, "frames the camera node decodes per second (the rest are dropped)", unit="Hz",
                              lo=0.0, hi=240.0, lo_open=True)
    exposure_s: float = param(0.02, "exposure time: a turn at w rad/s smears w * exposure * fx pixels", unit="s",
                              lo=0.0, hi=0.5)
    latency_s: float = param(0.05, "capture to message", unit="s", lo=0.0, hi=2.0)
    mount_height_m: float = param(0.25, "optical centre above the floor", unit="m", lo=0.0, hi=3.0)
    image_topic: str = param("/oakd/rgb/image_raw", "where the TurtleBot4 publishes this stream")
    blur_sigma_px: float = param(0.6, "optical blur of a frame", unit="px", lo=0.0, hi=20.0)
    noise_sigma: float = param(4.0, "sensor noise", unit="grey levels", lo=0.0, hi=100.0)
    lighting_gradient: float = param(0.3, "darkening across the frame (0..1)", lo=0.0, hi=1.0)
    contrast: float = param(0.8, "contrast (1: full)", lo=0.05, hi=1.0)
    jpeg_quality: int = param(80, "JPEG quality of the stream (0: raw)", lo=0, hi=100)

    def check(self):
        require("camera profile", "process_hz", self.process_hz, self.process_hz <= self.fps,
                f"cannot decode more frames than the camera publishes ({self.fps} Hz)")

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics(self.width, self.height, self.hfov_deg)


def load_camera_profile(name_or_path: str) -> CameraProfile:
    """A shipped profile by name, or a profile YAML file by path; one-line errors naming the file and key."""
    names = camera_profile_names()
    if name_or_path in names:
        path = str(resources.files("qrnav_prob.profiles").joinpath("data", "camera", f"{name_or_path}.yaml"))
    elif name_or_path.endswith((".yaml", ".yml")):
        path = name_or_path
    else:
        raise ConfigError("camera profile", f"unknown profile '{name_or_path}'{suggest(name_or_path, names)}; "
                                            f"one of {', '.join(names)} or a YAML file")
    return read_settings_file(CameraProfile, path)
