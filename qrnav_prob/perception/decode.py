"""QR decoding: pluggable raw backends and the project's reader, which reaches farther.

Backends return every code in a frame with its four corners (top-left,
top-right, bottom-right, bottom-left, pixels). ``SignReader`` (the default,
chosen by ``qrnav bench perception``) runs zxing-cpp on the frame, then, when
nothing decodes, on a 2x upscale, then on sharpened 3x upscaled crops around
candidate regions: dark, square-ish blobs with the texture of a QR code, found
with OpenCV. Corners from a crop are mapped back to the frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import zxingcpp


@dataclass(frozen=True)
class Detection:
    text: str
    corners: np.ndarray  # (4, 2) float, TL TR BR BL in frame pixels
    backend: str


def to_grey(frame: np.ndarray) -> np.ndarray:
    """BGR, RGB (colour order does not matter for QR) or grey uint8 to grey uint8."""
    a = np.asarray(frame)
    if a.ndim == 3 and a.shape[2] == 3:
        return cv2.cvtColor(a, cv2.COLOR_BGR2GRAY)
    if a.ndim == 3 and a.shape[2] == 4:
        return cv2.cvtColor(a, cv2.COLOR_BGRA2GRAY)
    if a.ndim == 2:
        return a if a.dtype == np.uint8 else cv2.normalize(a, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    raise ValueError(f"frame of shape {a.shape} is not an image")


class OpenCVBackend:
    name = "opencv"

    def __init__(self):
        self._det = cv2.QRCodeDetector()

    def decode(self, grey: np.ndarray) -> list[Detection]:
        ok, texts, points, _ = self._det.detectAndDecodeMulti(grey)
        if not ok or points is None:
            return []
        return [Detection(t, np.asarray(p, float).reshape(4, 2), self.name) for t, p in zip(texts, points, strict=False)
                if t]


class ArucoBackend(OpenCVBackend):
    name = "opencv-aruco"

    def __init__(self):
        self._det = cv2.QRCodeDetectorAruco()


class ZxingBackend:
    name = "zxing"

    def __init__(self, upscale: float = 1.0):
        self._zx = zxingcpp
        self.upscale = upscale
        if upscale != 1.0:
            self.name = f"zxing-x{upscale:g}"

    def decode(self, grey: np.ndarray) -> list[Detection]:
        img = grey
        if self.upscale != 1.0:
            img = cv2.resize(grey, None, fx=self.upscale, fy=self.upscale, interpolation=cv2.INTER_LINEAR)
        return _zxing(self._zx, img, 1.0 / self.upscale, (0.0, 0.0), self.name)


def _zxing(zx, img: np.ndarray, scale: float, offset: tuple[float, float], name: str) -> list[Detection]:
    out = []
    for r in zx.read_barcodes(np.ascontiguousarray(img), formats=zx.BarcodeFormat.QRCode):
        if not r.valid or not r.text:
            continue
        p = r.position
        pts = np.array([[p.top_left.x, p.top_left.y], [p.top_right.x, p.top_right.y],
                        [p.bottom_right.x, p.bottom_right.y], [p.bottom_left.x, p.bottom_left.y]], float)
        out.append(Detection(r.text, pts * scale + np.asarray(offset), name))
    return out


class PyzbarBackend:
    name = "pyzbar"

    def __init__(self):
        from pyzbar import pyzbar  # pyzbar: optional, and it needs the system's libzbar

        self._zb = pyzbar

    def decode(self, grey: np.ndarray) -> list[Detection]:
        out = []
        for r in self._zb.decode(grey):
            if r.type != "QRCODE":
                continue
            pts = np.array([[p.x, p.y] for p in r.polygon], float)
            if len(pts) != 4:
                continue
            out.append(Detection(r.data.decode("utf-8", "replace"), pts, self.name))
        return out


def raw_backends() -> list:
    """Every raw backend installed here."""
    backends = [OpenCVBackend(), ArucoBackend(), ZxingBackend(), ZxingBackend(2.0)]
    try:
        backends.append(PyzbarBackend())
    except (ImportError, OSError):
        pass
    return backends


class SignReader:
    """The project's reader: zxing, then zxing on a 2x upscale, then sharpened 3x crops of candidate regions."""

    name = "qrnav"

    def __init__(self, max_candidates: int = 3, crop_upscale: float = 3.0):
        self._zx = zxingcpp
        self.max_candidates = max_candidates
        self.crop_upscale = crop_upscale

    def decode(self, frame: np.ndarray) -> list[Detection]:
        grey = to_grey(frame)
        found = _zxing(self._zx, grey, 1.0, (0.0, 0.0), self.name)
        if found:
            return found
        up = cv2.resize(grey, None, fx=2.0, fy=2.0, interpolation=cv2.INTER_LINEAR)
        found = _zxing(self._zx, up, 0.5, (0.0, 0.0), self.name)
        if found:
            return found
        for x, y, w, h in self.candidates(grey)[: self.max_candidates]:
            crop = grey[y:y + h, x:x + w]
            big = cv2.resize(crop, None, fx=self.crop_upscale, fy=self.crop_upscale, interpolation=cv2.INTER_CUBIC)
            blur = cv2.GaussianBlur(big, (0, 0), self.crop_upscale * 0.6)
            sharp = cv2.addWeighted(big, 1.8, blur, -0.8, 0)
            for img in (sharp, _binarise(sharp)):
                found = _zxing(self._zx, img, 1.0 / self.crop_upscale, (float(x), float(y)), self.name)
                if found:
                    return found
        return []

    @staticmethod
    def candidates(grey: np.ndarray) -> list[tuple[int, int, int, int]]:
        """Boxes (x, y, w, h) around textured dark-and-light square regions, most QR-like first."""
        edges = cv2.morphologyEx(grey, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
        _, mask = cv2.threshold(edges, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        boxes = []
        gh, gw = grey.shape
        for c in contours:
            x, y, w, h = cv2.boundingRect(c)
            if w < 12 or h < 12 or w > gw / 2 or h > gh / 2:
                continue
            aspect = min(w, h) / max(w, h)
            fill = cv2.contourArea(c) / float(w * h)
            if aspect < 0.35 or fill < 0.4:
                continue
            pad = int(0.35 * max(w, h)) + 4
            x0, y0 = max(0, x - pad), max(0, y - pad)
            x1, y1 = min(gw, x + w + pad), min(gh, y + h + pad)
            boxes.append((aspect * fill, (x0, y0, x1 - x0, y1 - y0)))
        boxes.sort(key=lambda b: -b[0])
        return [b for _, b in boxes]


def _binarise(img: np.ndarray) -> np.ndarray:
    block = max(15, (min(img.shape) // 8) | 1)
    return cv2.adaptiveThreshold(img, 255, cv2.ADAPTIVE_THRESH_GAUSSIAN_C, cv2.THRESH_BINARY, block, 5)
