"""The navigator node over real DDS: odometry and kidnaps in, belief out; bad input keeps it running."""

import json
import math
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from std_msgs.msg import Bool, String  # noqa: E402

from qrnav_prob.ros.navigator_node import KIDNAP_QOS, NavigatorNode, set_yaw  # noqa: E402


def spin(ex, seconds, until=lambda: False):
    end = time.monotonic() + seconds
    while time.monotonic() < end and not until():
        ex.spin_once(timeout_sec=0.02)
    return until()


def odom(x, y, yaw, t):
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    set_yaw(m.pose.pose.orientation, yaw)
    return m


def test_odometry_kidnap_and_bad_input(graph):
    nav = NavigatorNode(context=graph, map="grid3", n_particles=500, start_mission=False)
    peer = rclpy.create_node("qrnav_nav_peer", context=graph)
    beliefs = []
    peer.create_subscription(String, "qrnav/belief", lambda m: beliefs.append(json.loads(m.data)), 10)
    odom_pub = peer.create_publisher(Odometry, "odom", 10)
    kidnap_pub = peer.create_publisher(Bool, "kidnap_status", KIDNAP_QOS)
    ex = SingleThreadedExecutor(context=graph)
    ex.add_node(nav)
    ex.add_node(peer)
    assert spin(ex, 10, lambda: odom_pub.get_subscription_count() > 0 and beliefs)
    t = 100.0
    for k in range(30):  # 3 m straight ahead
        odom_pub.publish(odom(0.1 * k, 0.0, 0.0, t))
        t += 0.1
        spin(ex, 0.02)
    spin(ex, 0.5)
    assert nav.estimator.stats["predicts"] >= 10
    # NaN, infinite, and backwards-in-time odometry: a warning each, the belief untouched, still running
    before = nav.estimator.stats["predicts"]
    warnings = nav.warnings
    odom_pub.publish(odom(float("nan"), 0.0, 0.0, t))
    odom_pub.publish(odom(float("inf"), 0.0, 0.0, t + 0.1))
    odom_pub.publish(odom(3.0, 0.0, 0.0, t - 50.0))
    assert spin(ex, 5, lambda: nav.warnings >= warnings + 3)
    assert nav.estimator.stats["predicts"] == before
    assert all(math.isfinite(v) for v in nav.estimator.belief().mean)
    # an unreadable sightings message is dropped with a warning too
    peer.create_publisher(String, "sightings", 10).publish(String(data="{not json"))
    assert spin(ex, 5, lambda: nav.warnings >= warnings + 4)
    # kidnap: lifted, then put down -> a global belief
    kidnap_pub.publish(Bool(data=True))
    assert spin(ex, 5, lambda: nav.estimator.lifted)
    kidnap_pub.publish(Bool(data=False))
    assert spin(ex, 5, lambda: not nav.estimator.lifted)
    beliefs.clear()
    assert spin(ex, 5, lambda: beliefs)
    assert beliefs[-1]["probability"] < 0.3 and not beliefs[-1]["converged"]
    ex.shutdown()
    nav.destroy_node()
    peer.destroy_node()
