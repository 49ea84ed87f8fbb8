import dataclasses
import math

import pytest

from qrnav_prob.headings import Heading
from qrnav_prob.navigation.decisions import NavigatorConfig
from qrnav_prob.navigation.goals import reading_point
from qrnav_prob.navigation.navigator import Navigator
from qrnav_prob.robot.config import RobotConfig


def _sign_for(model, node, heading):
    return next(s for s in model.signs if s.node == node and s.side == model.arrival_sides[heading])


@pytest.mark.parametrize("node, heading", [("E", Heading.EAST), ("E", Heading.SOUTH), ("B", Heading.WEST)])
def test_a_leg_ends_within_the_read_distance_of_its_sign(grid3, node, heading):
    sign = _sign_for(grid3, node, heading)
    approach = grid3.approach_point(node, heading)
    far = math.dist(approach, (sign.x, sign.y))
    assert reading_point(grid3, node, heading, far + 1.0) == approach  # the camera reads from there: unchanged
    assert reading_point(grid3, node, heading, 0.0) == approach
    x, y = reading_point(grid3, node, heading, 0.9)
    assert math.dist((x, y), (sign.x, sign.y)) == pytest.approx(0.9)
    # on the line from the approach point to the sign: the sign keeps its bearing from the robot
    assert math.dist(approach, (x, y)) + 0.9 == pytest.approx(far)


def test_the_navigator_drives_its_leg_to_the_reading_point(grid3):
    nav = Navigator(grid3, NavigatorConfig(read_distance_m=0.9))
    plan = nav._drive(0.0, "E", Heading.EAST, via=None)
    sign = _sign_for(grid3, "E", Heading.EAST)
    assert math.dist(plan[0].waypoints[-1], (sign.x, sign.y)) == pytest.approx(0.9)


@pytest.mark.parametrize("profile, nearer", [("tb4-720p", False), ("tb4-preview", True)])
def test_the_read_distance_comes_from_the_camera_profile(grid3, profile, nearer):
    """The stock preview reads only ~1 m with confidence, 720p beyond the 1.75 m from approach point to sign."""
    robot = RobotConfig()
    robot = dataclasses.replace(robot, camera=dataclasses.replace(robot.camera, profile=profile))
    cfg = robot.navigator_config()
    approach = grid3.approach_point("E", Heading.EAST)
    assert (reading_point(grid3, "E", Heading.EAST, cfg.read_distance_m) != approach) == nearer
    fixed = dataclasses.replace(robot, navigator=dataclasses.replace(robot.navigator, read_distance_m=50.0))
    assert fixed.navigator_config().read_distance_m == 50.0  # a value set is kept
