"""Launch both qrnav_prob nodes on the robot (needs launch_ros, which comes with an apt ROS install)."""

from importlib import resources

from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    params = str(resources.files("qrnav_prob.ros").joinpath("params", "turtlebot4.yaml"))
    return LaunchDescription([
        Node(executable="qrnav-camera-node", name="qrnav_camera", parameters=[params], output="screen"),
        Node(executable="qrnav-navigator-node", name="qrnav_navigator", parameters=[params], output="screen"),
    ])
