"""The shipped ROS params file is generated from the configuration dataclasses' defaults, and says so."""

from importlib import resources

import yaml

from qrnav_prob.robot.config import RobotConfig
from qrnav_prob.ros.node_config import ROBOT_SKIP, params_yaml
from qrnav_prob.settings import leaves


def test_the_shipped_params_file_is_the_generated_one():
    shipped = resources.files("qrnav_prob.ros").joinpath("params", "turtlebot4.yaml").read_text()
    assert shipped == params_yaml(), "regenerate it: qrnav ros params > qrnav_prob/ros/params/turtlebot4.yaml"


def test_every_robot_setting_has_a_parameter_and_a_description():
    doc = yaml.safe_load(params_yaml())
    nav = doc["qrnav_navigator"]["ros__parameters"]
    cam = doc["qrnav_camera"]["ros__parameters"]
    for leaf in leaves(RobotConfig()):
        holder = cam if leaf.path.startswith(ROBOT_SKIP) else nav  # the camera node's settings
        d = holder
        for part in leaf.path.split("."):
            d = d[part]
        assert d == (list(leaf.value) if isinstance(leaf.value, tuple) else leaf.value), leaf.path
        assert leaf.doc and f" {leaf.path}: " in params_yaml()
