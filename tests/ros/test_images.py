import cv2
import numpy as np
import pytest

from qrnav_prob.errors import InputError
from qrnav_prob.ros.images import compressed_size, compressed_to_bgr, image_to_bgr


def test_encodings():
    bgr = np.random.default_rng(0).integers(0, 255, (40, 50, 3), dtype=np.uint8)
    assert np.array_equal(image_to_bgr("bgr8", 40, 50, 150, bgr.tobytes()), bgr)
    assert np.array_equal(image_to_bgr("rgb8", 40, 50, 150, bgr[:, :, ::-1].tobytes()), bgr)
    grey = bgr[:, :, 0].copy()
    assert np.array_equal(image_to_bgr("mono8", 40, 50, 50, grey.tobytes()), grey)
    padded = np.zeros((40, 64), np.uint8)
    padded[:, :50] = grey  # row stride larger than the width
    assert np.array_equal(image_to_bgr("mono8", 40, 50, 64, padded.tobytes()), grey)
    ok, jpg = cv2.imencode(".jpg", bgr)
    assert compressed_to_bgr("jpeg", jpg.tobytes()).shape == (40, 50, 3)


@pytest.mark.parametrize("args, what", [
    (("yuv422", 40, 50, 100, b"\0" * 4000), "unsupported encoding"), (("bgr8", 0, 0, 0, b""), "empty image"),
    (("bgr8", 40, 50, 150, b"\0" * 200), "truncated image"), (("mono8", 20, 20, 20, b"\0" * 400), "smaller than 32"),
    (("mono8", 1, 4000, 4000, b"\0" * 4000), "smaller than 32"),
    (("mono8", 20000, 20000, 20000, b""), "more than the"),
])
def test_bad_images_are_refused_with_one_line(args, what):
    with pytest.raises(InputError, match=what):
        image_to_bgr(*args, topic="/oakd/rgb/preview/image_raw")


def test_bad_compressed():
    with pytest.raises(InputError, match="cannot decode"):
        compressed_to_bgr("jpeg", b"not a jpeg")
    with pytest.raises(InputError, match="empty"):
        compressed_to_bgr("jpeg", b"")


@pytest.mark.parametrize("ext", [".png", ".jpg"])
def test_a_compressed_image_declares_its_size_before_it_is_decoded(ext):
    img = np.zeros((300, 500, 3), np.uint8)
    ok, data = cv2.imencode(ext, img)
    assert compressed_size(data.tobytes()) == (500, 300)
    with pytest.raises(InputError, match="more than"):
        compressed_to_bgr(ext[1:], data.tobytes(), max_pixels=100_000)
