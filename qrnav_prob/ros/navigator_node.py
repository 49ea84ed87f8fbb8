"""navigator_node: the localiser and the mission navigator on the robot (rclpy), a thin adapter of RobotStack.

Subscribed (sensor data QoS, as the Create 3 and the lidar publish): `odom`
(nav_msgs/Odometry), `scan` (LaserScan, turned into base_link by its frame),
`kidnap_status` (irobot_create_msgs/KidnapStatus; std_msgs/Bool where that
package is absent); reliable: `sightings` (the camera node's JSON),
`initialpose` (PoseWithCovarianceStamped: a prior the signs can overrule).
Published: `qrnav/pose` (the whole belief's mean and covariance, reliable and
transient local, depth 1, as AMCL's `amcl_pose`), `qrnav/localisation`
(LOST / LOCALISING / LOCALISED with the probability, the top hypotheses and the
reason, at a fixed rate, transient local), `qrnav/belief`, `qrnav/status`,
`qrnav/particles` (a weighted resample), `qrnav/markers` (signs and top
hypotheses, where visualization_msgs is installed), `cmd_vel`, `goal_pose` or
Nav2's actions (see ``motion``), `discovery`, and `initialpose` for Nav2's AMCL
once localised and not contradicted since. Services (std_srvs/Trigger):
`qrnav/start`, `qrnav/pause`, `qrnav/resume`, `qrnav/restart`; and
`qrnav/reinitialize_global_localization` (std_srvs/Empty, as AMCL's).
Parameters: one per leaf of the configuration tree (``qrnav ros params``).
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool, String
from std_srvs.srv import Empty, Trigger

from ..errors import InputError
from ..mapfile import load_map
from ..navigation.executor import Executor
from ..navigation.navigator import Navigator
from ..records import Pose2D
from ..robot.config import RobotConfig
from ..robot.stack import RobotStack
from . import params
from .belief_outputs import RELIABLE, BeliefOutputs
from .conversions import (
    compose_odometry,
    covariance_3x3,
    parse_frame,
    scan_to_robot,
    stamp_seconds,
    yaw_of,
)
from .motion import Motion, nav2_available
from .node_config import ROBOT_SKIP, NavigatorNodeConfig
from .runner import exit_node, run_node

KIDNAP_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1)
STATUS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        history=HistoryPolicy.KEEP_LAST, depth=20)


class NavigatorNode(Node):
    def __init__(self, context=None, **overrides):
        super().__init__("qrnav_navigator", context=context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        self._declared_node = params.declare(self, NavigatorNodeConfig())
        self._declared_robot = params.declare(self, RobotConfig(), skip=ROBOT_SKIP)
        self.cfg = params.read(self, NavigatorNodeConfig(), self._declared_node)
        self.robot_cfg = params.read(self, RobotConfig(), self._declared_robot)
        self.model = load_map(self.cfg.map)
        rng = np.random.default_rng(self.robot_cfg.estimator.seed)
        executor_cfg = self.robot_cfg.executor
        if executor_cfg.motion == "nav2" and not nav2_available():
            self.get_logger().warning("executor.motion nav2: nav2_msgs is not importable here; drive goals go to "
                                      "goal_pose (bt_navigator) instead")
            executor_cfg = _replace(executor_cfg, motion="goal_pose")
        self.stack = RobotStack(self.model, self.robot_cfg.make_estimator(self.model, rng),
                                Navigator(self.model, self.robot_cfg.navigator_config()), Executor(executor_cfg))
        self.paused = False
        self.warnings = 0
        self._log_seen = self._events_seen = 0
        self._contradictions_seen = 0
        self._odom_history: collections.deque = collections.deque(maxlen=400)  # (t, odom pose): ~20 s at 20 Hz
        self._camera_silent = False
        self._discoveries_seen = 0
        self._tf = _tf_buffer(self)
        self._setup_io()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if self.cfg.mission_start == "immediately":
            self._start("the mission starts on launch")

    def _setup_io(self) -> None:
        self.create_subscription(Odometry, "odom", self._guard("odom", self._on_odom), qos_profile_sensor_data)
        self.create_subscription(LaserScan, "scan", self._guard("scan", self._on_scan), qos_profile_sensor_data)
        self.create_subscription(String, "sightings", self._guard("sightings", self._on_sightings), RELIABLE)
        self.create_subscription(PoseWithCovarianceStamped, "initialpose",
                                 self._guard("initialpose", self._on_initialpose), RELIABLE)
        try:
            from irobot_create_msgs.msg import KidnapStatus  # irobot_create_msgs: on the robot, not on PyPI

            self.create_subscription(KidnapStatus, "kidnap_status",
                                     self._guard("kidnap_status", lambda m: self._on_kidnap(m.is_kidnapped)),
                                     qos_profile_sensor_data)
        except ImportError:  # PyPI wheels: a std_msgs/Bool stand-in on the same topic
            self.create_subscription(Bool, "kidnap_status", self._guard("kidnap_status", lambda m: self._on_kidnap(
                m.data)), qos_profile_sensor_data)
        self.outputs = BeliefOutputs(self, self.robot_cfg.estimator.seed + 1)
        self.status_pub = self.create_publisher(String, "qrnav/status", STATUS_QOS)
        self.discovery_pub = self.create_publisher(String, "discovery", RELIABLE)
        self.motion = Motion(self, self.stack.executor.cfg.motion, self.cfg.frame_id, self.cfg.cmd_vel_topic,
                             RELIABLE, self._on_remote_result)
        services = (("qrnav/start", Trigger, self._srv_start), ("qrnav/pause", Trigger, self._srv_pause),
                    ("qrnav/resume", Trigger, self._srv_resume), ("qrnav/restart", Trigger, self._srv_restart),
                    ("qrnav/reinitialize_global_localization", Empty, self._srv_global))
        for name, srv, fn in services:
            self.create_service(srv, name, fn)
        self.create_timer(1.0 / self.cfg.tick_hz, self._guard("tick", self._tick))
        self.create_timer(1.0 / self.cfg.particles_hz, self._guard("particles", self.outputs.publish_particles))
        self.create_timer(1.0 / self.cfg.localisation_hz,
                          self._guard("localisation", self.outputs.publish_localisation))
        self._last_frame_clock: float | None = None  # set at the first tick (under sim time: the first /clock)

    # -- helpers ---------------------------------------------------------------------------------------
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _guard(self, topic: str, fn):
        """A callback that never takes the node down: any error on one message is one warning."""
        def wrapped(*args):
            try:
                return fn(*args)
            except InputError as exc:
                self._warn(f"{exc}; dropped")
            except Exception as exc:  # noqa: BLE001 (one bad message must not stop the robot)
                if not self.context.ok():
                    return None  # the node is stopping (a signal shut the context down): nothing to say
                self._warn(f"{topic}: {type(exc).__name__}: {str(exc)[:200]}; dropped")
            return None
        return wrapped

    def _warn(self, text: str) -> None:
        self.warnings += 1
        self.get_logger().warning(text)

    def _report(self, text: str, warn: bool = False) -> None:
        self.status_pub.publish(String(data=f"{self.stack.navigator.state.value}: {text}"))
        if warn:  # (rclpy wants one severity per call site)
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    # -- inputs --------------------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose
        t = stamp_seconds(msg.header.stamp) or self._now()
        pose = Pose2D(p.position.x, p.position.y, yaw_of(p.orientation))
        problem = self.stack.odometry(t, pose)
        if problem:
            self._warn(problem)
            return
        self._odom_history.append((t, pose))

    def _on_scan(self, msg: LaserScan) -> None:
        frame = msg.header.frame_id
        yaw = 0.0 if frame in ("", self.cfg.base_frame_id) else self._frame_yaw(frame)
        problem = self.stack.scan(scan_to_robot(msg, yaw))
        if problem:
            self._warn(problem)

    def _frame_yaw(self, frame: str) -> float:
        """The scan frame's yaw in base_link: from TF where tf2 runs, else the scan_frame_yaw_deg parameter."""
        if self._tf is not None:
            try:
                t = self._tf.lookup_transform(self.cfg.base_frame_id, frame, rclpy_time_zero())
                return yaw_of(t.transform.rotation)
            except Exception:  # noqa: BLE001 (no transform yet: the parameter stands in)
                pass
        return math.radians(self.cfg.scan_frame_yaw_deg)

    def _on_sightings(self, msg: String) -> None:
        now = self._now()
        self._last_frame_clock = now
        if self._camera_silent:
            self._camera_silent = False
            self._report("camera: frames are read again")
        records, payloads = parse_frame(msg.data, now)
        result = self.stack.frame(now, records, payloads)
        for w in result.warnings:
            self._warn(w)
        if records:
            self.outputs.publish_belief(result.associations[-1] if result.associations else None)
        self._check_contradiction()

    def _on_kidnap(self, lifted: bool) -> None:
        if lifted == self.stack.estimator.lifted:
            return
        self.stack.kidnap(self._now(), bool(lifted))
        self.motion.stop(self.stack.belief().mean)  # stops within this callback, before the next tick
        if not lifted:
            self.outputs.forwarded = False

    def _on_initialpose(self, msg: PoseWithCovarianceStamped) -> None:
        if self.outputs.is_own(msg):
            return  # our own, published for Nav2's AMCL
        if msg.header.frame_id != self.cfg.frame_id:
            self._warn(f"initialpose: frame '{msg.header.frame_id}' is not the map frame '{self.cfg.frame_id}'; "
                       "ignored (give the pose in the map frame)")
            return
        now = self._now()
        stamp = stamp_seconds(msg.header.stamp)
        if stamp and now - stamp > self.cfg.initialpose_max_age_s:
            self._warn(f"initialpose: {now - stamp:.1f} s old (at most {self.cfg.initialpose_max_age_s} s); ignored")
            return
        p = msg.pose.pose
        pose = Pose2D(p.position.x, p.position.y, yaw_of(p.orientation))
        pose = self._moved_since(pose, stamp) if stamp else pose
        problem = self.stack.initial_pose(now, pose, covariance_3x3(msg.pose.covariance))
        if problem:
            self._warn(problem)
            return
        self._report(f"operator's pose ({pose.x:.2f}, {pose.y:.2f}) taken as a prior")
        if not self.stack.started and self.cfg.mission_start in ("on_pose", "on_pose_or_request"):
            self._start("an operator's pose arrived")

    def _moved_since(self, pose: Pose2D, stamp: float) -> Pose2D:
        """The pose clicked at ``stamp``, moved by the odometry since then."""
        then = [h for h in self._odom_history if h[0] <= stamp]
        if not then or not self._odom_history:
            return pose
        return compose_odometry(pose, then[-1][1], self._odom_history[-1][1])

    def _on_remote_result(self, succeeded: bool) -> None:
        self.stack.remote_result(succeeded)

    # -- the tick ------------------------------------------------------------------------------------------
    def _tick(self) -> None:
        now = self._now()
        b = self.stack.belief()
        self.motion.arrived(b.mean, self.stack.executor.cfg.goal_tolerance_m)
        if self.paused or not self.stack.started:
            if self.paused:
                self.motion.twist(0.0, 0.0)  # paused: hold still
            self._check_camera(now)
            return
        cmd = self.stack.tick(now)
        self._announce_discoveries()
        self.motion.apply(cmd, b.mean)
        for _, text in self.stack.navigator.log[self._log_seen:]:
            self._report(text)
        self._log_seen = len(self.stack.navigator.log)
        for _, text in self.stack.executor.events[self._events_seen:]:
            self._report(text)
        self._events_seen = len(self.stack.executor.events)
        self._check_camera(now)

    def _announce_discoveries(self) -> None:
        if self.stack.discoveries != self._discoveries_seen:
            self._discoveries_seen = self.stack.discoveries
            self.discovery_pub.publish(String(data="START_DISCOVERY"))  # once per routine, as the original

    def _check_camera(self, now: float) -> None:
        if self._last_frame_clock is None or now < self._last_frame_clock:  # the first tick, or the clock reset
            self._last_frame_clock = now
        silent = now - self._last_frame_clock
        if silent > self.cfg.camera_timeout_s and not self._camera_silent:
            self._camera_silent = True  # said once per silence; the navigator goes on with odometry alone
            self._report(f"camera: no frame read for {silent:.1f} s (topic 'sightings' silent; is the camera node "
                         "running and its image topic publishing?)", warn=True)

    def _check_contradiction(self) -> None:
        est = self.stack.estimator
        if est.contradictions != self._contradictions_seen:
            self._contradictions_seen = est.contradictions
            self.outputs.forwarded = False
            self._report(f"localisation: {est.last_contradiction}", warn=True)

    # -- lifecycle -------------------------------------------------------------------------------------------
    def _start(self, why: str) -> None:
        self.stack.start(self._now())
        self._report(f"mission started ({why})")

    def _srv_start(self, request, response):
        if self.stack.started and not self.stack.navigator.finished:
            response.success, response.message = False, "the mission is already running"
        else:
            self._restart_navigator() if self.stack.navigator.finished else self._start("start requested")
            response.success, response.message = True, "mission started"
        return response

    def _srv_pause(self, request, response):
        if not self.stack.started or self.paused:
            response.success, response.message = False, "nothing to pause"
            return response
        self.paused = True
        self.stack.executor.cancel()
        self.motion.stop(self.stack.belief().mean)
        self._report("paused")
        response.success, response.message = True, "paused"
        return response

    def _srv_resume(self, request, response):
        if not self.paused:
            response.success, response.message = False, "not paused"
            return response
        self.paused = False
        self.stack.executor.set_plan(self.stack.navigator.resume(self._now(), self.stack.belief()))
        self._report("resumed")
        response.success, response.message = True, "resumed"
        return response

    def _srv_restart(self, request, response):
        self._restart_navigator()
        response.success, response.message = True, "mission restarted"
        return response

    def _restart_navigator(self) -> None:
        self.stack.executor.cancel()
        self.motion.stop(self.stack.belief().mean)
        self.stack.navigator = Navigator(self.model, self.robot_cfg.navigator_config())
        self._log_seen = 0
        self.paused = False
        self._start("restart requested")

    def _srv_global(self, request, response):
        self.stack.estimator.reset_global()
        self.outputs.forwarded = False
        self._report("global relocalisation requested: the belief is uniform again")
        return response

    # -- parameters -----------------------------------------------------------------------------------------
    def _on_set_parameters(self, changes):
        node_leaves = {leaf.path: leaf for leaf in self._declared_node}
        robot_leaves = {leaf.path: leaf for leaf in self._declared_robot}
        ours = [p for p in changes if p.name in node_leaves]
        robots = [p for p in changes if p.name in robot_leaves]
        cfg, why = params.check_change(self.cfg, node_leaves, ours)
        robot_cfg, why2 = params.check_change(self.robot_cfg, robot_leaves, robots) if cfg else (None, "")
        if cfg is None or robot_cfg is None:
            return SetParametersResult(successful=False, reason=why or why2)
        self.cfg, self.robot_cfg = cfg, robot_cfg
        self.stack.navigator.config = robot_cfg.navigator_config()
        self.stack.executor.cfg = _replace(self.stack.executor.cfg,
                                           goal_tolerance_m=robot_cfg.executor.goal_tolerance_m)
        return SetParametersResult(successful=True)


def _replace(cfg, **changes):
    return dataclasses.replace(cfg, **changes)


def _tf_buffer(node):
    """A TF buffer where tf2_ros is importable (an apt ROS install); None here, where scans fall back on the
    scan_frame_yaw_deg parameter."""
    try:
        from tf2_ros import Buffer, TransformListener  # tf2_ros: on the robot, not on PyPI
    except ImportError:
        return None
    buffer = Buffer()
    node._tf_listener = TransformListener(buffer, node)
    return buffer


def rclpy_time_zero():
    from rclpy.time import Time  # rclpy: (only with tf2)

    return Time()


def main(args=None) -> None:
    exit_node(run_node(NavigatorNode, args))
