import cv2
import pytest

from qrnav_prob.perception.pipeline import FrameReader


@pytest.fixture
def restore_opencv_threads():
    before = cv2.getNumThreads()
    yield
    cv2.setNumThreads(before)


def test_the_reader_sets_opencvs_threads_only_when_told(restore_opencv_threads):
    """The robot's budget is CPU: one thread costs least (idle pool threads spin); 0 is OpenCV's default."""
    FrameReader(66.0, 0.2, opencv_threads=1)
    assert cv2.getNumThreads() == 1
    FrameReader(66.0, 0.2)
    assert cv2.getNumThreads() == 1  # None leaves the process's setting alone
    cv2.setNumThreads(-1)
    default = cv2.getNumThreads()
    FrameReader(66.0, 0.2, opencv_threads=1)
    FrameReader(66.0, 0.2, opencv_threads=0)
    assert cv2.getNumThreads() == default
