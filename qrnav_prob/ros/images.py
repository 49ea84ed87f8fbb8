"""sensor_msgs Image / CompressedImage to numpy without cv_bridge (not on PyPI).

Plain functions over the message fields, so that they are tested without a ROS graph. Every problem raises
InputError naming the topic and what is wrong. Sizes are checked before anything is decoded: a 0.4 MB PNG
can declare 20000 x 20000 pixels, and decoding it took a camera node to 4.8 GB.
"""

from __future__ import annotations

import struct

import cv2
import numpy as np

from ..errors import InputError

CHANNELS = {"bgr8": 3, "rgb8": 3, "mono8": 1, "bgra8": 4, "rgba8": 4}
MIN_SIDE_PX = 32  # smaller frames cannot hold a readable code (and have no sensible intrinsics)
DEFAULT_MAX_PIXELS = 4096 * 4096
MAX_UNKNOWN_COMPRESSED_BYTES = 2 * 1024 * 1024  # a format whose size we cannot read first: only if small


def check_size(width: int, height: int, max_pixels: int, topic: str) -> None:
    if width < MIN_SIDE_PX or height < MIN_SIDE_PX:
        raise InputError(topic, f"{width}x{height} frame: smaller than {MIN_SIDE_PX} px a side")
    if width * height > max_pixels:
        raise InputError(topic, f"{width}x{height} frame: more than the {max_pixels} pixels accepted")


def image_to_bgr(encoding: str, height: int, width: int, step: int, data: bytes, topic: str = "image",
                 max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """A raw Image's fields to a BGR (or grey) uint8 array."""
    enc = (encoding or "").lower()
    if enc not in CHANNELS:
        raise InputError(topic, f"unsupported encoding '{encoding}' (bgr8, rgb8, mono8, bgra8, rgba8)")
    ch = CHANNELS[enc]
    if height <= 0 or width <= 0:
        raise InputError(topic, f"empty image ({width}x{height})")
    check_size(width, height, max_pixels, topic)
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


def compressed_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) a PNG or JPEG declares, read from its header without decoding it; None for others."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        return struct.unpack(">II", data[16:24])
    if data[:2] == b"\xff\xd8":
        i = 2
        while i + 9 < len(data):
            if data[i] != 0xFF:
                i += 1
                continue
            marker = data[i + 1]
            if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                i += 2
                continue
            length = struct.unpack(">H", data[i + 2:i + 4])[0]
            if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # a start-of-frame
                h, w = struct.unpack(">HH", data[i + 5:i + 9])
                return w, h
            i += 2 + length
        return None
    return None


def compressed_to_bgr(fmt: str, data: bytes, topic: str = "image/compressed",
                      max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    data = bytes(data)
    if not data:
        raise InputError(topic, "empty compressed image")
    size = compressed_size(data)
    if size is not None:
        check_size(size[0], size[1], max_pixels, topic)
    elif len(data) > MAX_UNKNOWN_COMPRESSED_BYTES:
        raise InputError(topic, f"{len(data)} bytes of format '{fmt}' whose size cannot be read before decoding "
                                "(PNG and JPEG can)")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(topic, f"cannot decode compressed image (format '{fmt}', {len(data)} bytes)")
    check_size(img.shape[1], img.shape[0], max_pixels, topic)
    return img
