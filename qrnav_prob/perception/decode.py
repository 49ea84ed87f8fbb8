"""QR decoding: pluggable raw backends and the project's reader, which reaches farther.

Backends return every code in a frame with its four corners (top-left,
top-right, bottom-right, bottom-left, pixels). ``SignReader`` (the default,
chosen by ``qrnav bench perception``) runs zxing-cpp on the frame, then, when
nothing decodes, on a 2x upscale (small frames only), then on sharpened 3x
upscaled crops around candidate regions: dark, square-ish blobs with the
texture of a QR code, found with OpenCV at half resolution. Corners from a crop are mapped back to the frame.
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


def _zxing(zx, img: np.ndarray, scale: float, offset: tuple[float, float], name: str,
           printed: bool = False, downscale: bool = True) -> list[Detection]:
    """zxing's QR codes in an image, corners scaled and offset back to the frame. ``printed``: only codes printed
    dark on light, any rotation found by the QR finder itself (zxing's inverted and 90-degree passes skipped:
    a quarter of its time, no code of ours lost). ``downscale``: zxing's own passes on downscaled copies, which
    read large blurred codes up close in a frame, and only repeat a smaller pass on an upscaled one."""
    out = []
    options = {"try_rotate": False, "try_invert": False} if printed else {}
    if not downscale:
        options["try_downscale"] = False
    for r in zx.read_barcodes(np.ascontiguousarray(img), formats=zx.BarcodeFormat.QRCode, **options):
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


CROP_SCALES = (2.0, 1.5)  # linear upscales of a candidate crop tried before the sharpened one
MAX_CROP_PX = 480  # ... none made larger than this on a side
FLAT_STD = 6.0  # grey levels: a candidate spread less than this (at half resolution) is a plain surface's noise
EDGE_FLOOR = 2.0 * FLAT_STD  # grey levels of gradient: the weakest module edge of a region that is not flat


class SignReader:
    """The project's reader: zxing, then (small frames) zxing on a 2x upscale, then sharpened 3x crops of candidate
    regions found at half resolution.

    What a frame pays: every frame the native pass (the only one with zxing's passes on downscaled copies: the
    others read upscaled images, whose downscaled copies repeat what the passes before them read); a frame
    without a code also the candidate search (a few morphology passes at quarter the pixels) and at most
    ``max_candidates`` crops, each read at 2x and 1.5x (what a full-frame 2x pass would read there), then
    sharpened at 3x, then (only if that does not read) binarised. The full-frame 2x upscale is kept only for
    frames narrower than ``full_upscale_below_px`` (the VGA and preview profiles, where it is cheap); at
    1280x720 it cost 5 ms a frame.
    """

    name = "qrnav"

    def __init__(self, max_candidates: int = 3, crop_upscale: float = 3.0, full_upscale_below_px: int = 960):
        self._zx = zxingcpp
        self.max_candidates = max_candidates
        self.crop_upscale = crop_upscale
        self.full_upscale_below_px = full_upscale_below_px

    def decode(self, frame: np.ndarray) -> list[Detection]:
        grey = to_grey(frame)
        found = _zxing(self._zx, grey, 1.0, (0.0, 0.0), self.name, printed=True)
        if found:
            return found
        if grey.shape[1] < self.full_upscale_below_px:
            up = cv2.resize(grey, None, fx=2.0, fy=2.0, interpolation=cv2.INTER_LINEAR)
            found = _zxing(self._zx, up, 0.5, (0.0, 0.0), self.name, printed=True, downscale=False)
            if found:
                return found
        for x, y, w, h in self.candidates(grey)[: self.max_candidates]:
            crop = grey[y:y + h, x:x + w]
            room = MAX_CROP_PX / max(w, h)  # upscaled crops stay this small: a code bigger than that needs none
            for scale in CROP_SCALES:  # what a full-frame 2x pass read, on the crop (zxing is scale-fussy)
                if min(scale, room) <= 1.05:
                    continue
                img = cv2.resize(crop, None, fx=min(scale, room), fy=min(scale, room), interpolation=cv2.INTER_LINEAR)
                found = _zxing(self._zx, img, 1.0 / min(scale, room), (float(x), float(y)), self.name, printed=True,
                               downscale=False)
                if found:
                    return found
            up = min(self.crop_upscale, room)
            if up <= 1.05:
                continue
            sharp = _sharpen(cv2.resize(crop, None, fx=up, fy=up, interpolation=cv2.INTER_CUBIC), up)
            for binarise in (False, True):  # (binarised only when the sharpened crop does not read)
                img = _binarise(sharp) if binarise else sharp
                found = _zxing(self._zx, img, 1.0 / up, (float(x), float(y)), self.name, printed=True,
                               downscale=False)
                if found:
                    return found
        return []

    @staticmethod
    def candidates(grey: np.ndarray) -> list[tuple[int, int, int, int]]:
        """Boxes (x, y, w, h) around textured dark-and-light square regions, most QR-like first.

        Searched at half resolution (a code small enough to need a crop is still a few pixels there), the
        boxes scaled back to the frame. The edge threshold is Otsu's, never below ``EDGE_FLOOR``: on a frame of
        plain walls Otsu splits their noise (a threshold of a few grey levels), and tracing that field of specks
        cost 1 ms at 640x360, for contours the flatness test would reject one by one; a faint code's edges drown
        in those specks, and stand out above the floor (module edges of a region of spread >= FLAT_STD).
        """
        half = grey.shape[1] >= 640
        small = cv2.resize(grey, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA) if half else grey
        k = 2 if half else 1
        edges = cv2.morphologyEx(small, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
        level, mask = cv2.threshold(edges, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        if level < EDGE_FLOOR:
            _, mask = cv2.threshold(edges, EDGE_FLOOR, 255, cv2.THRESH_BINARY)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5 if not half else 3,) * 2, np.uint8))
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        boxes = []
        gh, gw = grey.shape
        for c in contours:
            sx, sy, sw, sh = cv2.boundingRect(c)
            x, y, w, h = sx * k, sy * k, sw * k, sh * k
            if w < 12 or h < 12 or w > gw / 2 or h > gh / 2:
                continue
            aspect = min(w, h) / max(w, h)
            fill = cv2.contourArea(c) * k * k / float(w * h)
            if aspect < 0.35 or fill < 0.4:
                continue
            if cv2.meanStdDev(small[sy:sy + sh, sx:sx + sw])[1][0, 0] < FLAT_STD:
                continue  # Otsu on a frame of plain walls thresholds their noise: no code there to read
            pad = int(0.35 * max(w, h)) + 4
            x0, y0 = max(0, x - pad), max(0, y - pad)
            x1, y1 = min(gw, x + w + pad), min(gh, y + h + pad)
            boxes.append((aspect * fill, (x0, y0, x1 - x0, y1 - y0)))
        boxes.sort(key=lambda b: -b[0])
        return [b for _, b in boxes]


def _sharpen(big: np.ndarray, up: float) -> np.ndarray:
    """An unsharp mask of a crop upscaled ``up`` times: its module edges, blurred by the upscale, made steep.

    The mask's blur is OpenCV's stack blur, as wide as a Gaussian of sigma 0.6 ``up`` out to 3 sigma: its cost
    does not grow with the width, 0.29 ms a crop on the 720p mission stream against the Gaussian's 0.49. The
    sharpened crops read more (70 of the stream's 832 against 61; with the binarised pass 79 against 78), and the
    reader decodes as many of the perception bench's frames at each profile (428, 305 and 194 of 1296 each,
    against 428, 305 and 190).
    """
    width = int(round(6.0 * 0.6 * up)) | 1
    return cv2.addWeighted(big, 1.8, cv2.stackBlur(big, (width, width)), -0.8, 0)


BINARISE_OFFSET = 5  # grey levels below the local mean that still count as light
BINARISE_REDUCTION = 4  # the local mean is computed at this fraction of the crop's resolution


def _binarise(img: np.ndarray) -> np.ndarray:
    """Adaptive threshold against a Gaussian local mean over about an eighth of the crop (uneven light).

    OpenCV's ``adaptiveThreshold`` convolves the full crop with that Gaussian: 3 ms on a 480 px crop, which
    set the reader's p95 frame. A mean that smooth is as good at a quarter of the resolution, for a sixth of
    the time: of the 832 crops of the 720p mission stream that reached this pass when it came (691b3a7, before
    the stack blur of ``_sharpen``) it read 70, the full-resolution mean 63 (it differs on 2.4% of the pixels).
    """
    block = max(15, (min(img.shape) // 8) | 1)
    sigma = 0.3 * ((block - 1) * 0.5 - 1) + 0.8  # OpenCV's sigma for that kernel size
    small = cv2.resize(img, None, fx=1.0 / BINARISE_REDUCTION, fy=1.0 / BINARISE_REDUCTION,
                       interpolation=cv2.INTER_AREA)
    mean = cv2.GaussianBlur(small, (0, 0), sigma / BINARISE_REDUCTION, borderType=cv2.BORDER_REPLICATE)
    mean = cv2.resize(mean, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_LINEAR)
    return cv2.compare(cv2.subtract(img, mean, dtype=cv2.CV_16S), -BINARISE_OFFSET, cv2.CMP_GT)
