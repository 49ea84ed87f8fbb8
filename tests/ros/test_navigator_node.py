"""The navigator node over real DDS: odometry and kidnaps in, belief out; bad input keeps it running."""

import json
import math
import time
from contextlib import contextmanager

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


@contextmanager
def navigator_with_peer(graph, peer_name, **params):
    """A navigator node (no mission started), a peer node to talk to it, one executor; all torn down after."""
    nav = NavigatorNode(context=graph, start_mission=False, **params)
    peer = rclpy.create_node(peer_name, context=graph)
    ex = SingleThreadedExecutor(context=graph)
    ex.add_node(nav)
    ex.add_node(peer)
    try:
        yield nav, peer, ex
    finally:
        ex.shutdown()
        nav.destroy_node()
        peer.destroy_node()


def odom(x, y, yaw, t):
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = int(t), int((t % 1) * 1e9)
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    set_yaw(m.pose.pose.orientation, yaw)
    return m


def test_odometry_kidnap_and_bad_input(graph):
    with navigator_with_peer(graph, "qrnav_nav_peer", map="grid3", n_particles=500) as (nav, peer, ex):
        beliefs = []
        peer.create_subscription(String, "qrnav/belief", lambda m: beliefs.append(json.loads(m.data)), 10)
        odom_pub = peer.create_publisher(Odometry, "odom", 10)
        kidnap_pub = peer.create_publisher(Bool, "kidnap_status", KIDNAP_QOS)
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


def test_camera_silence_is_reported_once_and_its_return_too(graph):
    with navigator_with_peer(graph, "qrnav_nav_camera_peer", map="grid3", n_particles=300,
                             camera_timeout_s=0.5) as (nav, peer, ex):
        status = []
        peer.create_subscription(String, "qrnav/status", lambda m: status.append(m.data), 20)
        sightings = peer.create_publisher(String, "sightings", 10)
        assert spin(ex, 10, lambda: sightings.get_subscription_count() > 0)
        for _ in range(10):  # a camera node reading frames: an (empty) sightings message per frame
            sightings.publish(String(data=json.dumps({"stamp": 0.0, "sightings": []})))
            spin(ex, 0.1)
        assert not nav.camera_silent
        assert spin(ex, 5, lambda: any("no frame read" in s for s in status))
        spin(ex, 1.0)
        assert nav.camera_silent and sum("no frame read" in s for s in status) == 1 and "'sightings'" in status[-1]
        sightings.publish(String(data=json.dumps({"stamp": 0.0, "sightings": []})))
        assert spin(ex, 5, lambda: any("read again" in s for s in status)) and not nav.camera_silent


def test_kidnap_during_a_discovery_rotation_stops_it(graph):
    from geometry_msgs.msg import Twist

    with navigator_with_peer(graph, "qrnav_nav_discovery_peer", map="diem", n_particles=300) as (nav, peer, ex):
        twists, discovery = [], []
        peer.create_subscription(Twist, "cmd_vel", lambda m: twists.append(m.angular.z), 50)
        peer.create_subscription(String, "discovery", lambda m: discovery.append(m.data), 10)
        kidnap_pub = peer.create_publisher(Bool, "kidnap_status", KIDNAP_QOS)
        assert spin(ex, 10, lambda: kidnap_pub.get_subscription_count() > 0
                    and nav.discovery_pub.get_subscription_count())
        nav._set_plan(nav.navigator.start(nav._now(), nav.estimator.belief()))  # the mission starts by looking around
        assert spin(ex, 15, lambda: any(abs(w) > 0.5 for w in twists))  # the rotation is running
        assert "START_DISCOVERY" in discovery
        kidnap_pub.publish(Bool(data=True))
        assert spin(ex, 5, lambda: nav.estimator.lifted)
        twists.clear()
        spin(ex, 1.5)
        assert nav.navigator.state.value == "KIDNAPPED" and twists and all(w == 0.0 for w in twists[-3:])
        assert nav._plan == [] and nav._action is None
        kidnap_pub.publish(Bool(data=False))
        assert spin(ex, 5, lambda: nav.navigator.state.value != "KIDNAPPED")
        assert nav.estimator.belief().global_uncertainty


def test_its_own_initialpose_is_not_fed_back(graph):
    from geometry_msgs.msg import PoseWithCovarianceStamped

    with navigator_with_peer(graph, "qrnav_nav_initialpose_peer", map="grid3", n_particles=300) as (nav, peer, ex):
        pub = peer.create_publisher(PoseWithCovarianceStamped, "initialpose", 5)
        assert spin(ex, 10, lambda: pub.get_subscription_count() > 0)
        msg = PoseWithCovarianceStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 5
        msg.pose.pose.position.x, msg.pose.pose.position.y = 2.0, 3.0
        cov = [0.0] * 36
        cov[0] = cov[7] = 0.01
        cov[35] = 0.001
        msg.pose.covariance = cov
        nav._own_initialposes.add((7, 5))  # as if the node had published it itself after relocalising
        pub.publish(msg)
        spin(ex, 1.0)
        assert nav.estimator.belief().global_uncertainty  # ignored
        msg.header.stamp.sec = 8  # an operator's pose
        pub.publish(msg)
        assert spin(ex, 5, lambda: not nav.estimator.belief().global_uncertainty)
        assert abs(nav.estimator.belief().mean[0] - 2.0) < 0.3


def test_goals_go_to_goal_pose_without_nav2_msgs(graph):
    import importlib.util

    from geometry_msgs.msg import PoseStamped

    from qrnav_prob.navigation.actions import DriveTo

    if importlib.util.find_spec("nav2_msgs") is not None:
        pytest.skip("nav2_msgs is importable here: goals go to the NavigateToPose action")
    with navigator_with_peer(graph, "qrnav_nav_goal_peer", map="grid3", n_particles=300) as (nav, peer, ex):
        goals = []
        peer.create_subscription(PoseStamped, "goal_pose", goals.append, 5)
        assert nav._nav2 is None
        assert spin(ex, 10, lambda: nav.goal_pub.get_subscription_count() > 0)
        nav._send_goal(DriveTo(((4.0, 5.0),), math.pi / 2, "B", "NORTH"))
        assert spin(ex, 5, lambda: goals)
        g = goals[0]
        assert (g.pose.position.x, g.pose.position.y, g.header.frame_id) == (4.0, 5.0, "map")
        assert 2 * math.atan2(g.pose.orientation.z, g.pose.orientation.w) == pytest.approx(math.pi / 2)


def test_parameters_are_validated_when_set(graph):
    from rclpy.parameter import Parameter

    from qrnav_prob.errors import ConfigError

    nav = NavigatorNode(context=graph, map="diem", start_mission=False)
    ok = nav.set_parameters([Parameter("confidence_threshold", value=0.99), Parameter("camera_timeout_s", value=5.0)])
    assert all(r.successful for r in ok)
    assert nav.navigator.config.confidence_threshold == 0.99 and nav.camera_timeout == 5.0
    for name, value in [("confidence_threshold", 0.3), ("confidence_threshold", float("nan")),
                        ("goal_tolerance_m", -1.0), ("camera_timeout_s", 0.0)]:
        result = nav.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and name in result.reason, (name, value, result.reason)
    refused = nav.set_parameters([Parameter("map", value="grid3")])[0]
    assert not refused.successful and "read at start" in refused.reason
    assert nav.navigator.config.confidence_threshold == 0.99 and nav.model.name == "DIEM"  # nothing changed
    nav.destroy_node()
    with pytest.raises(ConfigError, match="goal_tolerance_m"):
        NavigatorNode(context=graph, map="diem", start_mission=False, goal_tolerance_m=-0.5)
