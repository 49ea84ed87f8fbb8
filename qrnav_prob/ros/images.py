"""sensor_msgs Image / CompressedImage to numpy without cv_bridge (not on PyPI); cv_bridge when present.

Plain functions over the message fields so that they are tested without a
ROS graph. Every problem raises InputError naming the encoding or the size.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import InputError

CHANNELS = {"bgr8": 3, "rgb8": 3, "mono8": 1, "bgra8": 4, "rgba8": 4}


def image_to_bgr(encoding: str, height: int, width: int, step: int, data: bytes, topic: str = "image") -> np.ndarray:
    """A raw Image's fields to a BGR (or grey) uint8 array."""
    enc = (encoding or "").lower()
    if enc not in CHANNELS:
        raise InputError(topic, f"unsupported encoding '{encoding}' (bgr8, rgb8, mono8, bgra8, rgba8)")
    ch = CHANNELS[enc]
    if height <= 0 or width <= 0:
        raise InputError(topic, f"empty image ({width}x{height})")
    step = step or width * ch
    if step < width * ch or len(data) < step * height:
        raise InputError(topic, f"truncated image: {len(data)} bytes for {width}x{height} {encoding} (step {step})")
    buf = np.frombuffer(bytes(data[: step * height]), np.uint8).reshape(height, step)[:, : width * ch]
    img = buf.reshape(height, width, ch) if ch > 1 else buf.reshape(height, width)
    if enc == "rgb8":
        return cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    if enc == "rgba8":
        return cv2.cvtColor(img, cv2.COLOR_RGBA2BGR)
    if enc == "bgra8":
        return cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img


def compressed_to_bgr(fmt: str, data: bytes, topic: str = "image/compressed") -> np.ndarray:
    if not data:
        raise InputError(topic, "empty compressed image")
    img = cv2.imdecode(np.frombuffer(bytes(data), np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(topic, f"cannot decode compressed image (format '{fmt}', {len(data)} bytes)")
    return img
