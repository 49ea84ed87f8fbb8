import math
import subprocess
import sys

import cv2
import numpy as np
import pytest

from qrnav_prob.bench.perception import bench_world
from qrnav_prob.perception import decode
from qrnav_prob.perception.decode import EDGE_FLOOR, OpenCVBackend, SignReader, ZxingBackend, to_grey
from qrnav_prob.perception.render import REALISTIC, CameraRenderer, qr_sheet
from qrnav_prob.profiles.camera import CameraIntrinsics

OAKD_RGB = CameraIntrinsics(640, 480, 69.0)  # the 640x480 stream these tests were written for


def frame_at(payload, distance, yaw_deg=0.0, degradation=None, seed=0):
    world = bench_world(payload)
    psi = math.radians(yaw_deg)
    cam = (0.9 - distance * math.cos(psi), -distance * math.sin(psi))
    look = math.atan2(-cam[1], 0.9 - cam[0])
    r = CameraRenderer(world, OAKD_RGB)
    return r.render((cam[0], cam[1], look), np.random.default_rng(seed), degradation or REALISTIC.__class__())


def test_reads_a_real_rendered_sign_with_corners():
    frame = frame_at("LEFT", 1.0)
    found = SignReader().decode(frame)
    assert [d.text for d in found] == ["LEFT"]
    c = found[0].corners
    assert c.shape == (4, 2) and c[1, 0] > c[0, 0] and c[3, 1] > c[0, 1]  # TL, TR, BR, BL


@pytest.mark.parametrize("layout", ["bgr", "rgb", "grey"])
def test_accepts_bgr_rgb_and_grey(layout):
    frame = frame_at("STOP", 0.8)
    img = {"bgr": frame, "rgb": frame[:, :, ::-1].copy(), "grey": to_grey(frame)}[layout]
    assert [d.text for d in SignReader().decode(img)] == ["STOP"]


def test_reaches_farther_than_the_raw_backends():
    """Against the best raw backend too (zxing on a 2x upscale): measured at 2.6 m, 6 frames: ours 6, zxing 2x 2,
    zxing 0, OpenCV 0."""
    far = [frame_at("STRAIGHTON", 2.6, 10, REALISTIC, seed=s) for s in range(6)]
    ours = sum(any(d.text == "STRAIGHTON" for d in SignReader().decode(f)) for f in far)
    raw = {b.name: sum(any(d.text == "STRAIGHTON" for d in b.decode(to_grey(f))) for f in far)
           for b in (ZxingBackend(), ZxingBackend(upscale=2.0), OpenCVBackend())}
    assert ours >= 5 and all(ours > n for n in raw.values()), (ours, raw)


def test_several_codes_in_one_frame():
    canvas = np.full((480, 640), 200, np.uint8)
    for i, text in enumerate(["LEFT", "RIGHT"]):
        sheet = cv2.resize(qr_sheet(text), (150, 150), interpolation=cv2.INTER_AREA)
        canvas[150:300, 60 + 300 * i:210 + 300 * i] = sheet
    assert sorted(d.text for d in SignReader().decode(canvas)) == ["LEFT", "RIGHT"]


def test_empty_frame_finds_nothing():
    assert SignReader().decode(np.zeros((480, 640, 3), np.uint8)) == []


def test_decode_cli(tmp_path):
    good = tmp_path / "sign.png"
    cv2.imwrite(str(good), frame_at("GOBACK", 1.2))
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((100, 100), 255, np.uint8))
    r = subprocess.run([sys.executable, "-m", "qrnav_prob.cli", "decode", str(good), str(blank)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0
    assert r.stdout.splitlines() == [f"{good}: GOBACK", f"{blank}: none"]


def test_decode_cli_escapes_what_it_prints_and_fails_on_what_it_cannot_read(tmp_path):
    forged = tmp_path / "forged.png"
    cv2.imwrite(str(forged), qr_sheet("LEFT\nfake.png: STOP\x1b[2J"))
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image at all")
    r = subprocess.run([sys.executable, "-m", "qrnav_prob.cli", "decode", str(forged), str(empty), str(junk),
                        str(tmp_path / "missing.png")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = r.stdout.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{forged}: LEFT") and lines[0].isprintable(), lines  # no forgery
    errors = r.stderr.splitlines()
    assert len(errors) == 3 and all("cannot read an image" in e for e in errors), r.stderr
    assert [name in e for name, e in zip(("empty", "junk", "missing"), errors, strict=True)] == [True] * 3


def test_a_plain_walls_noise_is_no_candidate_but_a_small_code_is():
    """Otsu on the edges of a plain, noisy wall thresholds the noise into blobs; reading them cost ~1 ms of zxing
    each on the 720p mission stream. A code too small for the native pass still gives its candidate."""
    rng = np.random.default_rng(3)
    wall = np.clip(rng.normal(140.0, 3.0, (720, 1280)), 0, 255).astype(np.uint8)
    wall = cv2.GaussianBlur(wall, (0, 0), 1.0)
    assert SignReader.candidates(wall) == []
    code = cv2.resize(qr_sheet("LEFT"), (40, 40), interpolation=cv2.INTER_AREA)
    wall[300:340, 600:640] = code
    boxes = SignReader.candidates(wall)
    assert any(x <= 600 and y <= 300 and x + w >= 640 and y + h >= 340 for x, y, w, h in boxes), boxes


def test_a_faint_small_code_on_a_noisy_wall_gives_its_candidate():
    """On a wall's noise Otsu's edge threshold falls to a few grey levels, and a faint code's edges drown in the
    specks; never below EDGE_FLOOR, the code printed at 30 grey levels of contrast (a dim corridor) stands out."""
    rng = np.random.default_rng(4)
    wall = np.clip(rng.normal(140.0, 3.0, (720, 1280)), 0, 255)
    sheet = cv2.resize(qr_sheet("RIGHT"), (48, 48), interpolation=cv2.INTER_AREA) / 255.0
    wall[400:448, 200:248] = 125.0 + 30.0 * sheet
    wall = cv2.GaussianBlur(wall.astype(np.uint8), (0, 0), 1.0)
    edges = cv2.morphologyEx(cv2.resize(wall, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA),
                             cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8))
    assert cv2.threshold(edges, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)[0] < EDGE_FLOOR  # the floor's case
    boxes = SignReader.candidates(wall)
    assert any(x <= 200 and y <= 400 and x + w >= 248 and y + h >= 448 for x, y, w, h in boxes), boxes


def _reads_and_binarised(monkeypatch, frame):
    """What the reader reads in a frame, and the crops it binarised on the way."""
    binarised = []
    real = decode._binarise
    monkeypatch.setattr(decode, "_binarise", lambda img: binarised.append(img) or real(img))
    return [d.text for d in SignReader().decode(frame)], binarised


def test_a_crop_is_binarised_only_when_its_sharpened_copy_does_not_read(monkeypatch):
    """The binarised pass cost 3 ms on a 480 px crop, and was paid on every sharpened crop, read or not."""
    assert _reads_and_binarised(monkeypatch, frame_at("STRAIGHTON", 3.0, 10, REALISTIC, seed=3)) == (["STRAIGHTON"],
                                                                                                      [])
    texts, binarised = _reads_and_binarised(monkeypatch, frame_at("STRAIGHTON", 3.0, 10, REALISTIC, seed=2))
    assert texts == ["STRAIGHTON"] and len(binarised) == 1  # this one reads only binarised


def test_the_binarised_crop_is_opencvs_adaptive_threshold_within_a_few_pixels(monkeypatch):
    """The local mean at a quarter of the resolution, against OpenCV's full-resolution Gaussian mean (block an
    eighth of the crop, offset 5): the same light / dark call on all but a few percent of the pixels (measured on
    the mission stream's 832 crops: 2.4% on average), and the crop still reads."""
    _, binarised = _reads_and_binarised(monkeypatch, frame_at("STRAIGHTON", 3.0, 10, REALISTIC, seed=2))
    sharp = binarised[0]
    ours = decode._binarise(sharp)
    block = max(15, (min(sharp.shape) // 8) | 1)
    full = cv2.adaptiveThreshold(sharp, 255, cv2.ADAPTIVE_THRESH_GAUSSIAN_C, cv2.THRESH_BINARY, block, 5)
    assert ours.shape == sharp.shape and ours.dtype == np.uint8 and set(np.unique(ours)) <= {0, 255}
    assert np.mean(ours != full) < 0.05
    assert [d.text for d in ZxingBackend().decode(ours)] == ["STRAIGHTON"]
