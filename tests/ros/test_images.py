import cv2
import numpy as np
import pytest

from qrnav_prob.errors import InputError
from qrnav_prob.ros.images import compressed_to_bgr, image_to_bgr


def test_encodings():
    bgr = np.random.default_rng(0).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    assert np.array_equal(image_to_bgr("bgr8", 4, 5, 15, bgr.tobytes()), bgr)
    assert np.array_equal(image_to_bgr("rgb8", 4, 5, 15, bgr[:, :, ::-1].tobytes()), bgr)
    grey = bgr[:, :, 0].copy()
    assert np.array_equal(image_to_bgr("mono8", 4, 5, 5, grey.tobytes()), grey)
    padded = np.zeros((4, 8), np.uint8)
    padded[:, :5] = grey  # row stride larger than the width
    assert np.array_equal(image_to_bgr("mono8", 4, 5, 8, padded.tobytes()), grey)
    ok, jpg = cv2.imencode(".jpg", bgr)
    assert compressed_to_bgr("jpeg", jpg.tobytes()).shape == (4, 5, 3)


@pytest.mark.parametrize("args, what", [
    (("yuv422", 4, 5, 10, b"\0" * 40), "unsupported encoding"), (("bgr8", 0, 0, 0, b""), "empty image"),
    (("bgr8", 4, 5, 15, b"\0" * 20), "truncated image"),
])
def test_bad_images_are_refused_with_one_line(args, what):
    with pytest.raises(InputError, match=what):
        image_to_bgr(*args, topic="/oakd/rgb/preview/image_raw")


def test_bad_compressed():
    with pytest.raises(InputError, match="cannot decode"):
        compressed_to_bgr("jpeg", b"not a jpeg")
    with pytest.raises(InputError, match="empty"):
        compressed_to_bgr("jpeg", b"")
