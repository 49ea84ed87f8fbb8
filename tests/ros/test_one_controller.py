"""The robot runs what the simulator measures: the ROS node and RobotStack give the same commands on one stream."""

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from qrnav_prob.estimation.dead_reckoning import DeadReckoning  # noqa: E402,F401
from qrnav_prob.mapfile import load_map  # noqa: E402
from qrnav_prob.navigation.executor import Executor  # noqa: E402
from qrnav_prob.navigation.navigator import Navigator  # noqa: E402
from qrnav_prob.records import Pose2D  # noqa: E402
from qrnav_prob.robot.config import RobotConfig  # noqa: E402
from qrnav_prob.robot.stack import RobotStack  # noqa: E402
from qrnav_prob.ros.conversions import scan_to_robot, set_yaw  # noqa: E402
from qrnav_prob.ros.navigator_node import NavigatorNode  # noqa: E402
from qrnav_prob.settings import override  # noqa: E402

OVERRIDES = {"estimator.pf.n_particles": 300}
TICKS = 60


def stamp(t):
    return Time(sec=int(t), nanosec=int(round((t - math.floor(t)) * 1e9)))


def scripted(k):
    """The k-th odometry pose (turning slowly, as a base would while the navigator looks around) and a scan."""
    t = 0.1 * k
    pose = (0.01 * k, 0.0, 0.15 * k)
    msg = LaserScan(angle_min=-math.pi, angle_max=math.pi, angle_increment=2 * math.pi / 180, range_min=0.05,
                    range_max=12.0)
    msg.header.frame_id = "base_link"
    msg.header.stamp = stamp(t)
    msg.ranges = [2.0 + math.sin(3 * a + 0.1 * k) for a in np.linspace(-math.pi, math.pi, 180, endpoint=False)]
    return t, pose, msg


def test_the_ros_node_and_the_stack_give_the_same_commands(graph):
    model = load_map("grid3")
    cfg = override(RobotConfig(), OVERRIDES)
    stack = RobotStack(model, cfg.make_estimator(model, np.random.default_rng(cfg.estimator.seed)),
                       Navigator(model, cfg.navigator), Executor(cfg.executor))
    stack.start(0.0)
    expected = []
    for k in range(1, TICKS + 1):
        t, pose, scan = scripted(k)
        stack.odometry(t, Pose2D(*pose))
        stack.scan(scan_to_robot(scan, 0.0))
        stack.frame(t, [])
        c = stack.tick(t)
        expected.append((round(c.v, 9), round(c.w, 9)))

    nav = NavigatorNode(context=graph, map="grid3", mission_start="immediately", use_sim_time=True, **OVERRIDES)
    peer = rclpy.create_node("qrnav_one_controller_peer", context=graph)
    ex = SingleThreadedExecutor(context=graph)
    ex.add_node(nav)
    ex.add_node(peer)
    got = []
    peer.create_subscription(Twist, "cmd_vel", lambda m: got.append((round(m.linear.x, 9), round(m.angular.z, 9))),
                             100)
    clock = peer.create_publisher(Clock, "/clock", 10)
    odom = peer.create_publisher(Odometry, "odom", qos_profile_sensor_data)
    scans = peer.create_publisher(LaserScan, "scan", qos_profile_sensor_data)
    frames = peer.create_publisher(String, "sightings", 10)
    try:
        end = time.monotonic() + 10
        while time.monotonic() < end and not (clock.get_subscription_count() and odom.get_subscription_count()
                                              and nav.motion.cmd_pub.get_subscription_count()):
            ex.spin_once(timeout_sec=0.05)
        clock.publish(Clock(clock=stamp(0.0)))
        _spin(ex, 0.3)
        nav.stack.started = False  # started at its construction's clock; start again at simulated time 0
        nav.stack.start(0.0)
        got.clear()
        for k in range(1, TICKS + 1):
            t, pose, scan = scripted(k)
            m = Odometry()
            m.header.stamp = stamp(t)
            m.pose.pose.position.x, m.pose.pose.position.y = pose[0], pose[1]
            set_yaw(m.pose.pose.orientation, pose[2])
            odom.publish(m)
            scans.publish(scan)
            frames.publish(String(data='{"stamp": 0, "sightings": []}'))
            assert _spin(ex, 5, lambda p=pose, t=t: nav.stack.odom is not None and abs(nav.stack.odom.x - p[0]) < 1e-9
                         and nav.stack.scan_ is not None and abs(nav.stack.scan_.stamp - t) < 1e-6)
            n = len(got)
            clock.publish(Clock(clock=stamp(t)))
            assert _spin(ex, 5, lambda n=n: len(got) > n), f"no command at tick {k}"
        assert got == expected
        assert any(abs(v) > 0.05 or abs(w) > 0.1 for v, w in expected)  # it drove or turned: worth comparing
    finally:
        ex.shutdown()
        nav.destroy_node()
        peer.destroy_node()


def _spin(ex, seconds, until=lambda: False):
    end = time.monotonic() + seconds
    while time.monotonic() < end and not until():
        ex.spin_once(timeout_sec=0.01)
    return until()


def test_the_camera_watchdog_counts_simulated_time(graph):
    """Defect 10: it counted wall time and flapped under load; a stopped simulation is not a silent camera."""
    nav = NavigatorNode(context=graph, map="grid3", mission_start="on_request", camera_timeout_s=1.0,
                        use_sim_time=True, **OVERRIDES)
    peer = rclpy.create_node("qrnav_watchdog_peer", context=graph)
    ex = SingleThreadedExecutor(context=graph)
    ex.add_node(nav)
    ex.add_node(peer)
    status = []
    peer.create_subscription(String, "qrnav/status", lambda m: status.append(m.data), 20)
    clock = peer.create_publisher(Clock, "/clock", 10)
    frames = peer.create_publisher(String, "sightings", 10)
    try:
        assert _spin(ex, 10, lambda: clock.get_subscription_count() > 0 and frames.get_subscription_count() > 0)
        clock.publish(Clock(clock=stamp(10.0)))
        _spin(ex, 0.3)
        frames.publish(String(data='{"stamp": 10, "sightings": []}'))
        _spin(ex, 0.3)
        _spin(ex, 2.5)  # 2.5 s of wall time, no simulated time: no silence
        assert not any("no frame read" in s for s in status)
        for k in range(1, 30):  # 2.9 simulated seconds without a frame: silence, said once
            clock.publish(Clock(clock=stamp(10.0 + 0.1 * k)))
            _spin(ex, 0.02)
        assert _spin(ex, 3, lambda: any("no frame read" in s for s in status))
        assert sum("no frame read" in s for s in status) == 1
    finally:
        ex.shutdown()
        nav.destroy_node()
        peer.destroy_node()
