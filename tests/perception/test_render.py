import math

import numpy as np

from qrnav_prob.headings import Heading
from qrnav_prob.perception.decode import SignReader
from qrnav_prob.perception.render import REALISTIC, CameraRenderer


def test_seeded_frames_are_identical(diem):
    r = CameraRenderer(diem)
    x, y = diem.approach_point("C", Heading.NORTH)
    a = r.render((x, y, 0.0), np.random.default_rng(5), REALISTIC)
    b = r.render((x, y, 0.0), np.random.default_rng(5), REALISTIC)
    c = r.render((x, y, 0.0), np.random.default_rng(6), REALISTIC)
    assert a.shape == (480, 640, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_walls_occlude_signs(diem):
    r = CameraRenderer(diem)
    sign = next(s for s in diem.signs if s.key == "C/DOWN")
    # from the corridor B-D (behind the wall) looking straight at C's sign: nothing to read
    behind = (sign.x - 2.0, sign.y - 8.0, math.atan2(8.0, 2.0))
    assert diem.free.contains(behind[0], behind[1])
    assert not r.visible(behind, sign)
    assert SignReader().decode(r.render(behind)) == []
    x, y = diem.approach_point("C", Heading.NORTH)
    assert r.visible((x, y, 0.0), sign)


def test_signs_are_not_read_from_behind(diem):
    r = CameraRenderer(diem)
    sign = next(s for s in diem.signs if s.key == "C/DOWN")
    back = (sign.x - 1.0 * math.cos(sign.yaw), sign.y - 1.0 * math.sin(sign.yaw), sign.yaw)
    assert not r.visible(back, sign)
