"""The navigator node over real DDS, as an outside client sees it: QoS, initial poses, lifecycle, outputs, input."""

import json
import math
import time
from contextlib import contextmanager

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseArray, PoseStamped, PoseWithCovarianceStamped, Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import Bool, String  # noqa: E402
from std_srvs.srv import Empty, Trigger  # noqa: E402

from qrnav_prob.headings import Heading  # noqa: E402
from qrnav_prob.ros.conversions import set_yaw  # noqa: E402
from qrnav_prob.ros.navigator_node import NavigatorNode  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def spin(ex, seconds, until=lambda: False):
    end = time.monotonic() + seconds
    while time.monotonic() < end and not until():
        ex.spin_once(timeout_sec=0.02)
    return until()


@contextmanager
def navigator_with_peer(graph, peer_name, **params):
    """A navigator node (mission on request), a peer node to talk to it, one executor; all torn down after."""
    params.setdefault("mission_start", "on_request")
    nav = NavigatorNode(context=graph, **params)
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


def pose_msg(x, y, yaw, frame="map", stamp=None, sigma=0.05):
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = frame
    if stamp is not None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = int(stamp), int((stamp % 1) * 1e9)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    set_yaw(msg.pose.pose.orientation, yaw)
    cov = [0.0] * 36
    cov[0] = cov[7] = sigma**2
    cov[35] = math.radians(3.0) ** 2
    msg.pose.covariance = cov
    return msg


SMALL = {"estimator.pf.n_particles": 500}


def test_best_effort_odometry_like_the_create3_is_heard(graph):
    """Defect 1: odom was subscribed reliable; a best-effort publisher (the Create 3) reached nothing."""
    with navigator_with_peer(graph, "qrnav_nav_qos_peer", map="grid3", **SMALL) as (nav, peer, ex):
        pub = peer.create_publisher(Odometry, "odom", qos_profile_sensor_data)
        assert spin(ex, 10, lambda: pub.get_subscription_count() > 0)
        t = 100.0
        for k in range(30):
            pub.publish(odom(0.1 * k, 0.0, 0.0, t))
            t += 0.1
            spin(ex, 0.03)
        assert spin(ex, 5, lambda: nav.stack.estimator.stats["predicts"] >= 10)


def test_pose_and_localisation_are_latched_and_describe_the_whole_belief(graph):
    """Defects 6 and 10: a transient-local subscriber (as nav2_simple_commander's for amcl_pose) gets qrnav/pose;
    while the belief is global its covariance is the whole map's, and the status says LOST."""
    with navigator_with_peer(graph, "qrnav_nav_pose_peer", map="grid3", **SMALL) as (nav, peer, ex):
        spin(ex, 1.5)  # the node has published before this subscriber exists: it must still get the last one
        poses, states = [], []
        peer.create_subscription(PoseWithCovarianceStamped, "qrnav/pose", poses.append, LATCHED)
        peer.create_subscription(String, "qrnav/localisation", lambda m: states.append(json.loads(m.data)), LATCHED)
        assert spin(ex, 10, lambda: poses and states)
        cov = np.array(poses[-1].pose.covariance).reshape(6, 6)
        assert math.sqrt(cov[0, 0]) > 3.0 and math.sqrt(cov[1, 1]) > 3.0  # the cloud spans the map
        assert states[-1]["state"] == "LOST" and "top" in states[-1] and states[-1]["reason"]
        # an operator's pose: the belief is then compact and so is the published covariance
        pub = peer.create_publisher(PoseWithCovarianceStamped, "initialpose", 5)
        assert spin(ex, 10, lambda: pub.get_subscription_count() > 0)
        x, y = nav.model.approach_point("E", Heading.NORTH)
        pub.publish(pose_msg(x, y, nav.model.heading_yaw(Heading.NORTH)))
        assert spin(ex, 5, lambda: not nav.stack.belief().global_uncertainty)
        poses.clear()
        assert spin(ex, 5, lambda: poses)
        cov = np.array(poses[-1].pose.covariance).reshape(6, 6)
        assert math.sqrt(max(cov[0, 0], cov[1, 1])) < 3.0


def test_particles_are_a_weighted_resample(graph):
    """Defect 10: the particle picture showed zero-weight particles (62% in walls); now drawn by weight."""
    with navigator_with_peer(graph, "qrnav_nav_particles_peer", map="grid3", **SMALL) as (nav, peer, ex):
        got = []
        peer.create_subscription(PoseArray, "qrnav/particles", got.append, 5)
        pub = peer.create_publisher(PoseWithCovarianceStamped, "initialpose", 5)
        assert spin(ex, 10, lambda: pub.get_subscription_count() > 0)
        x, y = nav.model.approach_point("E", Heading.NORTH)
        pub.publish(pose_msg(x, y, nav.model.heading_yaw(Heading.NORTH)))
        assert spin(ex, 5, lambda: not nav.stack.belief().global_uncertainty)
        # drive the cloud partly into a wall, so that some particles have no weight
        nav.stack.estimator.weights[:] = np.where(nav.model.free.contains(*nav.stack.estimator.poses[:, :2].T),
                                                  nav.stack.estimator.weights, 0.0)
        nav.stack.estimator.poses[:50, 0] += 100.0
        nav.stack.estimator.weights[:50] = 0.0
        nav.stack.estimator.weights /= nav.stack.estimator.weights.sum()
        got.clear()
        assert spin(ex, 5, lambda: got)
        xy = np.array([(p.position.x, p.position.y) for p in got[-1].poses])
        assert len(xy) > 100 and nav.model.free.contains(xy[:, 0], xy[:, 1]).all()


def test_an_initialpose_in_another_frame_off_the_map_or_stale_is_refused(graph):
    """Defect 2: frames, off-map poses and stamps were ignored."""
    with navigator_with_peer(graph, "qrnav_nav_initialpose_peer", map="grid3", **SMALL) as (nav, peer, ex):
        pub = peer.create_publisher(PoseWithCovarianceStamped, "initialpose", 5)
        assert spin(ex, 10, lambda: pub.get_subscription_count() > 0)
        x, y = nav.model.approach_point("E", Heading.NORTH)
        for msg in (pose_msg(x, y, 0.0, frame="odom"), pose_msg(x, y, 0.0, frame=""), pose_msg(500.0, 500.0, 0.0),
                    pose_msg(5.0, 5.0, 0.0)):  # inside a block between corridors
            before = nav.warnings
            pub.publish(msg)
            assert spin(ex, 5, lambda b=before: nav.warnings > b)
            assert nav.stack.belief().global_uncertainty
        assert not nav.stack.started  # none of them started the mission


def test_an_initialpose_stamp_applies_the_odometry_since(graph):
    with navigator_with_peer(graph, "qrnav_nav_stamp_peer", map="grid3", **SMALL) as (nav, peer, ex):
        odom_pub = peer.create_publisher(Odometry, "odom", qos_profile_sensor_data)
        pub = peer.create_publisher(PoseWithCovarianceStamped, "initialpose", 5)
        assert spin(ex, 10, lambda: pub.get_subscription_count() > 0 and odom_pub.get_subscription_count() > 0)
        now = nav.get_clock().now().nanoseconds * 1e-9
        t0 = now - 3.0
        for k in range(31):  # 3 m straight ahead, from 3 s ago to now
            odom_pub.publish(odom(0.1 * k, 0.0, 0.0, t0 + 0.1 * k))
            spin(ex, 0.02)
        spin(ex, 0.5)
        x, y = 10.0, 2.0  # in GRID3's west-east corridor at x = 10? (the E column: x = 10, y from 0 to 20)
        pub.publish(pose_msg(x, y, math.pi / 2, stamp=t0 + 0.05, sigma=0.02))
        assert spin(ex, 5, lambda: not nav.stack.belief().global_uncertainty)
        mean = nav.stack.belief().mean
        assert mean[1] == pytest.approx(y + 3.0, abs=0.3)  # clicked 3 m ago, driven 3 m north since


def test_the_mission_waits_for_a_start_and_the_node_outlives_it(graph):
    """Defect 4: the mission turned on launch and the node exited when it ended."""
    with navigator_with_peer(graph, "qrnav_nav_lifecycle_peer", map="grid3", **SMALL) as (nav, peer, ex):
        twists, status = [], []
        peer.create_subscription(Twist, "cmd_vel", lambda m: twists.append((m.linear.x, m.angular.z)), 50)
        peer.create_subscription(String, "qrnav/status", lambda m: status.append(m.data), 50)
        clients = {n: peer.create_client(Trigger, f"qrnav/{n}") for n in ("start", "pause", "resume", "restart")}
        glob = peer.create_client(Empty, "qrnav/reinitialize_global_localization")
        odom_pub = peer.create_publisher(Odometry, "odom", qos_profile_sensor_data)  # the base: standing still
        peer.create_timer(0.05, lambda: odom_pub.publish(odom(0.0, 0.0, 0.0, nav.get_clock().now().nanoseconds
                                                               * 1e-9)))
        assert spin(ex, 10, lambda: all(c.service_is_ready() for c in clients.values()) and glob.service_is_ready())
        spin(ex, 2.0)
        assert not nav.stack.started and not any(w != 0 for _, w in twists)  # idle: no motion

        def call(name):
            fut = clients[name].call_async(Trigger.Request())
            assert spin(ex, 5, fut.done)
            return fut.result()

        assert call("start").success
        moving = lambda recent: any(abs(v) > 0.01 or abs(w) > 0.3 for v, w in recent)  # noqa: E731
        assert spin(ex, 10, lambda: moving(twists))  # looks or drives for evidence (the policy's choice)
        assert not call("start").success  # already running
        assert call("pause").success
        twists.clear()
        spin(ex, 1.0)
        assert twists and all(v == 0 and w == 0 for v, w in twists[-3:])
        assert call("resume").success
        assert spin(ex, 10, lambda: moving(twists[-20:]))
        nav.stack.estimator.set_pose(*_pose_at(nav, "E"))
        fut = glob.call_async(Empty.Request())
        assert spin(ex, 5, fut.done) and nav.stack.belief().global_uncertainty
        assert call("restart").success and any("restart" in s for s in status)


def _pose_at(nav, node):
    from qrnav_prob.records import Pose2D

    x, y = nav.model.approach_point(node, Heading.NORTH)
    return Pose2D(x, y, nav.model.heading_yaw(Heading.NORTH)), np.diag([0.01, 0.01, 0.001])


def test_a_kidnap_stops_the_robot_and_the_goal_pose_goal_within_one_tick(graph):
    """Defect 5: on the goal_pose path nothing cancelled the goal; the robot drove on 1.38 m while lifted."""
    with navigator_with_peer(graph, "qrnav_nav_kidnap_peer", map="grid3", **SMALL,
                             **{"executor.motion": "goal_pose"}) as (nav, peer, ex):
        goals, twists = [], []
        peer.create_subscription(PoseStamped, "goal_pose", goals.append, 10)
        peer.create_subscription(Twist, "cmd_vel", lambda m: twists.append((m.linear.x, m.angular.z)), 50)
        kidnap = peer.create_publisher(Bool, "kidnap_status", qos_profile_sensor_data)
        assert spin(ex, 10, lambda: kidnap.get_subscription_count() > 0
                    and nav.motion.goal_pub.get_subscription_count() > 0)
        pose, cov = _pose_at(nav, "E")
        nav.stack.estimator.set_pose(pose, cov)
        nav._start("test")
        from qrnav_prob.navigation.actions import DriveTo

        nav.stack.executor.set_plan([DriveTo(((10.0, 18.0),), math.pi / 2, "H", "NORTH")])
        assert spin(ex, 5, lambda: goals)  # the leg's goal went to bt_navigator
        n_goals = len(goals)
        kidnap.publish(Bool(data=True))
        assert spin(ex, 0.5 + 1.0 / nav.cfg.tick_hz, lambda: len(goals) > n_goals)
        stop = goals[-1]
        mean = nav.stack.estimator.lift_pose
        assert math.hypot(stop.pose.position.x - mean[0], stop.pose.position.y - mean[1]) < 0.5  # the stop plan
        assert spin(ex, 1.0, lambda: twists) and twists[-1] == (0.0, 0.0)


def test_a_scan_in_the_lidar_frame_is_turned_into_base_link(graph):
    """Defect 7: the TurtleBot4's lidar frame is yawed 90 degrees; its 'ahead' is the robot's left."""
    with navigator_with_peer(graph, "qrnav_nav_scan_peer", map="grid3", **SMALL) as (nav, peer, ex):
        pub = peer.create_publisher(LaserScan, "scan", qos_profile_sensor_data)
        assert spin(ex, 10, lambda: pub.get_subscription_count() > 0)
        msg = LaserScan(angle_min=-math.pi, angle_max=math.pi, angle_increment=2 * math.pi / 360, range_min=0.05,
                        range_max=12.0)
        msg.header.frame_id = "rplidar_link"
        angles = -math.pi + np.arange(360) * msg.angle_increment
        msg.ranges = [0.5 if abs(a) < 0.2 else math.inf for a in angles]  # something close along the lidar's x
        pub.publish(msg)
        assert spin(ex, 5, lambda: nav.stack.scan_ is not None)
        s = nav.stack.scan_
        assert s.clearance(math.pi / 2) == pytest.approx(0.5, abs=0.01)  # the robot's left
        assert s.clearance(0.0) == s.max_range_m  # nothing ahead of the robot


@pytest.mark.parametrize("payload", [
    "[" * 100000, json.dumps({"sightings": [{"payload": "LEFT", "range_m": 1.0, "bearing_rad": 0.0,
                                             "range_sigma_m": 1e300, "bearing_sigma_rad": 0.01}]}),
    json.dumps({"sightings": [{"payload": "LEFT", "range_m": 1.0, "bearing_rad": 0.0, "range_sigma_m": 0.05,
                               "bearing_sigma_rad": 0.01}] * 100000}),
    "{not json", json.dumps({"sightings": "LEFT"}), "\udcff" * 10,
    json.dumps({"sightings": [], "payloads": "LEFT"}), json.dumps({"sightings": [], "payloads": [1, None]}),
    json.dumps({"sightings": [], "payloads": ["x" * 100000]}),
])
def test_a_hostile_sightings_message_is_one_warning_and_the_node_carries_on(graph, payload):
    with navigator_with_peer(graph, "qrnav_nav_hostile_peer", map="grid3", **SMALL) as (nav, peer, ex):
        pub = peer.create_publisher(String, "sightings", 10)
        assert spin(ex, 10, lambda: pub.get_subscription_count() > 0)
        before = nav.warnings
        t0 = time.monotonic()
        try:
            pub.publish(String(data=payload))
        except Exception:  # noqa: BLE001 (a string rclpy itself refuses to send is no threat to the node)
            return
        assert spin(ex, 10, lambda: nav.warnings > before)
        assert time.monotonic() - t0 < 8.0  # no callback stuck for minutes
        assert np.all(np.isfinite(nav.stack.estimator.weights))
        good = json.dumps({"stamp": 0.0, "sightings": []})
        pub.publish(String(data=good))
        assert spin(ex, 5, lambda: nav._last_frame_clock is not None and nav._last_frame_clock > 0)


def test_parameters_have_descriptors_and_live_ones_are_applied(graph):
    """Defect 9: no descriptors; accepted values never applied."""
    from rclpy.parameter import Parameter

    from qrnav_prob.errors import QrnavError

    nav = NavigatorNode(context=graph, map="diem", mission_start="on_request")
    d = nav.describe_parameters(["navigator.confidence_threshold", "estimator.pf.n_particles", "camera_timeout_s"])
    assert all(x.description for x in d) and not d[0].read_only and d[1].read_only
    assert d[0].floating_point_range and d[0].floating_point_range[0].to_value == 1.0
    ok = nav.set_parameters([Parameter("navigator.confidence_threshold", value=0.99),
                             Parameter("camera_timeout_s", value=5.0),
                             Parameter("executor.goal_tolerance_m", value=0.2)])
    assert all(r.successful for r in ok), [r.reason for r in ok]
    assert nav.stack.navigator.config.confidence_threshold == 0.99 and nav.cfg.camera_timeout_s == 5.0
    assert nav.stack.executor.cfg.goal_tolerance_m == 0.2
    for name, value in [("navigator.confidence_threshold", 0.3), ("navigator.confidence_threshold", float("nan")),
                        ("executor.goal_tolerance_m", -1.0), ("camera_timeout_s", 0.0)]:
        result = nav.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful, (name, value)
    refused = nav.set_parameters([Parameter("map", value="grid3")])[0]
    assert not refused.successful and nav.model.name == "DIEM"
    nav.destroy_node()
    for bad in ({"executor.goal_tolerance_m": -0.5}, {"tick_hz": 0.0}, {"estimator.seed": -1},
                {"estimator.pf.n_particles": "many"}, {"map": "nowhere.yaml"}):
        with pytest.raises(QrnavError):
            NavigatorNode(context=graph, **bad)


def test_the_shipped_rviz_config_shows_what_the_node_publishes(graph):
    """Every qrnav topic the RViz config displays is one the navigator publishes, under the same QoS durability."""
    from pathlib import Path

    import yaml

    import qrnav_prob.ros

    config = yaml.safe_load((Path(qrnav_prob.ros.__file__).parent / "rviz" / "qrnav.rviz").read_text())
    displays = config["Visualization Manager"]["Displays"]
    shown = {d["Topic"]["Value"]: d["Topic"] for d in displays if "Topic" in d and d.get("Enabled")}
    ours = {t for t in shown if t.startswith("/qrnav/")}
    assert {"/qrnav/particles", "/qrnav/pose", "/qrnav/markers/signs", "/qrnav/markers/hypotheses"} <= ours
    with navigator_with_peer(graph, "qrnav_nav_rviz_peer", map="grid3", **SMALL) as (nav, peer, ex):
        spin(ex, 0.5)
        published = dict(nav.get_publisher_names_and_types_by_node(nav.get_name(), nav.get_namespace()))
        assert ours <= set(published), ours - set(published)
        for topic in ours:
            info = nav.get_publishers_info_by_topic(topic)
            latched = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in info)
            # a transient-local display of a volatile topic would show nothing: the config must match the node
            assert (shown[topic].get("Durability Policy") == "Transient Local") <= latched, topic
