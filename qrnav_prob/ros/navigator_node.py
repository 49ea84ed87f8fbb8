"""navigator_node: the localiser and the mission navigator on the robot (rclpy).

Thin: odometry, sightings (from camera_node), kidnap status and initial poses
become the core's records; the core's belief and actions become messages.
Subscribed: `odom` (nav_msgs/Odometry), `sightings` (std_msgs/String JSON, see
camera_node), `kidnap_status` (irobot_create_msgs/KidnapStatus, best effort,
keep last 1; std_msgs/Bool on the same topic when irobot_create_msgs is not
importable), `initialpose` (PoseWithCovarianceStamped).
Published: `qrnav/pose` (PoseWithCovarianceStamped), `qrnav/particles`
(PoseArray), `qrnav/belief` (String JSON: node, heading, probability,
converged, ess, mean, std, top states), `qrnav/status` (String: state and
decisions), `goal_pose` (PoseStamped, Nav2's bt_navigator listens there),
`cmd_vel` (Twist: discovery rotations, evidence drives), `discovery`
(String START_DISCOVERY), `initialpose` once relocalised, so Nav2's AMCL follows.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time

import numpy as np
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Bool, String

from ..errors import ConfigError, InputError, QrnavError
from ..estimation import DEFAULT_ESTIMATOR, OdometryIncrement, Pose2D, Sighting, SignAssociation, make_estimator
from ..estimation.particle_filter import ParticleFilterConfig
from ..mapfile import load_map
from ..navigation.actions import DriveForward, DriveTo, Rotate, Wait, explore_direction
from ..navigation.discovery import discovery_sequence
from ..navigation.navigator import Navigator, NavigatorConfig
from .runner import run_node

KIDNAP_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1)


def yaw_of(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def set_yaw(q, yaw: float) -> None:
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


LIVE_PARAMETERS = ("confidence_threshold", "goal_tolerance_m", "camera_timeout_s")  # may change while running
RECENT_SIGHTING_S = 1.0  # a reading this fresh (ROS time) is read again under an operator's initial pose


def _parameter_problem(name: str, value) -> str | None:
    """Why a live parameter's value is refused (None: fine)."""
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        return f"must be a finite number, got {value!r}"
    if name == "confidence_threshold":
        try:
            NavigatorConfig(confidence_threshold=float(value))
        except QrnavError as exc:
            return str(exc)
    elif value <= 0:
        return f"must be > 0, got {value!r}"
    return None


class NavigatorNode(Node):
    def __init__(self, context=None, **overrides):
        super().__init__("qrnav_navigator", context=context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        # defaults mirror the core's config dataclasses
        defaults = {"map": "diem", "estimator": DEFAULT_ESTIMATOR, "n_particles": ParticleFilterConfig().n_particles,
                    "random_seed": 0, "confidence_threshold": NavigatorConfig().confidence_threshold,
                    "frame_id": "map", "tick_hz": 10.0, "particles_hz": 2.0,
                    "goal_tolerance_m": 0.3, "start_mission": True, "camera_timeout_s": 3.0}
        for name, value in defaults.items():
            self.declare_parameter(name, value)
        p = {name: self.get_parameter(name).value for name in defaults}
        for name in LIVE_PARAMETERS:
            problem = _parameter_problem(name, p[name])
            if problem:
                raise ConfigError(f"parameter {name}", problem)
        self.model = load_map(p["map"])
        self.frame_id = p["frame_id"]
        self.estimator = make_estimator(p["estimator"], self.model, np.random.default_rng(int(p["random_seed"])),
                                        **({"n_particles": int(p["n_particles"])} if p["estimator"] == "pf" else {}))
        self.navigator = Navigator(self.model, NavigatorConfig(confidence_threshold=float(p["confidence_threshold"])))
        self.goal_tolerance = float(p["goal_tolerance_m"])
        self._last_odom: tuple[Pose2D, float] | None = None
        self._plan: list = []
        self._action = None
        self._action_start: dict = {}
        self._published_relocalised = False
        self._recent: tuple[float, list[Sighting]] = (-math.inf, [])  # the last sightings message, for initialpose
        self._own_initialposes: set[tuple[int, int]] = set()  # stamps we published: never fed back to us
        self.camera_timeout = float(p["camera_timeout_s"])
        self._last_camera = time.monotonic()  # the camera node sends `sightings` for every frame it reads
        self.camera_silent = False
        self._log_seen = 0
        self.warnings = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_subscription(Odometry, "odom", self._on_odom, 20)
        self.create_subscription(String, "sightings", self._on_sightings, 20)
        self.create_subscription(PoseWithCovarianceStamped, "initialpose", self._on_initialpose, 5)
        self.create_subscription(LaserScan, "scan", self._on_scan, qos_profile_sensor_data)
        self._scan: LaserScan | None = None
        try:
            from irobot_create_msgs.msg import KidnapStatus  # irobot_create_msgs: on the robot, not on PyPI

            self.create_subscription(KidnapStatus, "kidnap_status", lambda m: self._on_kidnap(m.is_kidnapped),
                                     KIDNAP_QOS)
        except ImportError:  # PyPI wheels: a std_msgs/Bool stand-in on the same topic
            self.create_subscription(Bool, "kidnap_status", lambda m: self._on_kidnap(m.data), KIDNAP_QOS)
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped, "qrnav/pose", 5)
        self.particles_pub = self.create_publisher(PoseArray, "qrnav/particles", 2)
        self.belief_pub = self.create_publisher(String, "qrnav/belief", 5)
        self.status_pub = self.create_publisher(String, "qrnav/status", 20)
        self.goal_pub = self.create_publisher(PoseStamped, "goal_pose", 5)
        self.cmd_pub = self.create_publisher(Twist, "cmd_vel", 5)
        self.discovery_pub = self.create_publisher(String, "discovery", 5)
        self.initialpose_pub = self.create_publisher(PoseWithCovarianceStamped, "initialpose", 5)
        self._nav2 = self._navigate_to_pose_client()
        self._goal_handle = None
        self._goal_outcome: str | None = None  # Nav2's verdict on the current goal: "succeeded" or "failed"
        self.create_timer(1.0 / float(p["tick_hz"]), self._tick)
        self.create_timer(1.0 / float(p["particles_hz"]), self._publish_particles)
        if p["start_mission"]:
            self._set_plan(self.navigator.start(self._now(), self.estimator.belief()))

    # -- inputs ------------------------------------------------------------------------------------
    def _warn(self, text: str) -> None:
        self.warnings += 1
        self.get_logger().warning(text)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        try:
            pose = Pose2D(p.position.x, p.position.y, yaw_of(p.orientation))
            if self._last_odom is not None:
                self.estimator.predict(OdometryIncrement(self._last_odom[0], pose, self._last_odom[1], t))
        except InputError as exc:
            self._warn(f"odom: {exc.what}; message dropped")
            if "backwards" in exc.what or "absurd" in exc.what:
                self._last_odom = None  # restart the increments from the next good message
            return
        self._last_odom = (pose, t)

    def _on_scan(self, msg: LaserScan) -> None:
        self._scan = msg

    def _clearance(self, rel_angle: float, width: float = 0.25) -> float:
        """Smallest lidar range within +-width of rel_angle (inf without a scan)."""
        s = self._scan
        if s is None or not s.ranges:
            return math.inf
        r = np.asarray(s.ranges, float)
        a = s.angle_min + np.arange(len(r)) * s.angle_increment
        d = np.abs((a - rel_angle + np.pi) % (2 * np.pi) - np.pi)
        sel = r[(d <= width) & np.isfinite(r)]
        return float(sel.min()) if len(sel) else math.inf

    def _on_set_parameters(self, params):
        """Live parameters are validated and applied; the rest are read at start and refused here."""
        for prm in params:
            if prm.name not in LIVE_PARAMETERS:
                return SetParametersResult(successful=False, reason=f"{prm.name} is read at start: restart the node")
            problem = _parameter_problem(prm.name, prm.value)
            if problem:
                return SetParametersResult(successful=False, reason=f"{prm.name}: {problem}")
        for prm in params:
            if prm.name == "confidence_threshold":
                self.navigator.config = dataclasses.replace(self.navigator.config,
                                                            confidence_threshold=float(prm.value))
            elif prm.name == "goal_tolerance_m":
                self.goal_tolerance = float(prm.value)
            elif prm.name == "camera_timeout_s":
                self.camera_timeout = float(prm.value)
        return SetParametersResult(successful=True)

    def _on_sightings(self, msg: String) -> None:
        self._last_camera = time.monotonic()
        if self.camera_silent:
            self.camera_silent = False
            self._report("camera: frames are read again")
        try:
            data = json.loads(msg.data)
            items = data["sightings"]
            records = [Sighting(payload=s["payload"], range_m=float(s["range_m"]),
                                bearing_rad=float(s["bearing_rad"]), range_sigma_m=float(s["range_sigma_m"]),
                                bearing_sigma_rad=float(s["bearing_sigma_rad"]),
                                sign_yaw_rad=None if s.get("sign_yaw_rad") is None else float(s["sign_yaw_rad"]),
                                sign_yaw_sigma_rad=float(s.get("sign_yaw_sigma_rad", 0.2)),
                                yaw_ambiguous=bool(s.get("yaw_ambiguous", True)), stamp=self._now())
                       for s in items]
        except (ValueError, KeyError, TypeError) as exc:
            self._warn(f"sightings: unreadable message ({type(exc).__name__}: {exc}); dropped")
            return
        except QrnavError as exc:
            self._warn(f"sightings: {exc}; dropped")
            return
        if records:
            self._recent = (self._now(), records)
        for z in records:
            self._fuse(z)

    def _fuse(self, z: Sighting) -> None:
        self.estimator.update(z)
        belief = self.estimator.belief()
        signs = self.estimator.sign_probabilities(z)
        self._publish_belief(belief, signs)  # what the navigator acts on goes out before it acts
        plan = self.navigator.on_sighting(self._now(), z, belief, signs)
        if plan is not None:
            self._set_plan(plan)

    def _on_kidnap(self, lifted: bool) -> None:
        if lifted and not self.estimator.lifted:
            self.estimator.kidnapped()
            self._set_plan(self.navigator.on_kidnapped(self._now()))
            self.cmd_pub.publish(Twist())
        elif not lifted and self.estimator.lifted:
            self.estimator.released()
            self._last_odom = None
            self._published_relocalised = False
            self._set_plan(self.navigator.on_released(self._now(), self.estimator.belief()))

    def _on_initialpose(self, msg: PoseWithCovarianceStamped) -> None:
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) in self._own_initialposes:
            return  # our own relocalisation, published for Nav2's AMCL
        p = msg.pose.pose
        cov6 = np.array(msg.pose.covariance, float).reshape(6, 6)
        cov = cov6[np.ix_([0, 1, 5], [0, 1, 5])]
        try:
            self.estimator.set_pose(Pose2D(p.position.x, p.position.y, yaw_of(p.orientation)), cov)
        except InputError as exc:
            self._warn(f"initialpose: {exc.what}; ignored")
            return
        # The camera reads a sign once and does not repeat it for 15 s; when the operator's pose arrives just
        # after that reading (DDS discovery order at start-up), read it again under the new prior.
        stamp, records = self._recent
        if self._now() - stamp <= RECENT_SIGHTING_S:
            for z in records:
                self._fuse(z)

    # -- actions --------------------------------------------------------------------------------------
    def _set_plan(self, plan) -> None:
        self._cancel_goal()  # a new plan replaces the current Nav2 goal (a kidnap cancels it)
        self._plan = list(plan or [])
        self._action = None
        self.cmd_pub.publish(Twist())
        if self._plan and self._plan == discovery_sequence():
            self.discovery_pub.publish(String(data="START_DISCOVERY"))  # once per routine, as the original

    def _tick(self) -> None:
        b = self.estimator.belief()
        self._publish_belief(b)
        plan = self.navigator.on_tick(self._now(), b)
        if plan is not None:
            self._set_plan(plan)
        self._run_action(b)
        for _t, text in self.navigator.log[self._log_seen:]:
            self._report(text)
        self._log_seen = len(self.navigator.log)
        silent_s = time.monotonic() - self._last_camera
        if silent_s > self.camera_timeout and not self.camera_silent:
            self.camera_silent = True  # said once per silence; the navigator goes on with odometry alone
            self.warnings += 1
            self._report(f"camera: no frame read for {silent_s:.1f} s (topic 'sightings' silent; is the camera "
                         "node running and its image topic publishing?)", warn=True)

    def _report(self, text: str, warn: bool = False) -> None:
        self.status_pub.publish(String(data=f"{self.navigator.state.value}: {text}"))
        if warn:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)

    def _run_action(self, b) -> None:
        if self._action is None:
            if not self._plan:
                return
            self._action = self._plan.pop(0)
            self._action_start = {"t": self._now(), "odom": self._last_odom}
            if isinstance(self._action, DriveTo):
                self._send_goal(self._action)
        a, now = self._action, self._now()
        done = False
        if isinstance(a, Wait):
            done = now - self._action_start["t"] >= a.seconds
        elif isinstance(a, Rotate):
            duration = abs(a.angle_rad) / a.speed_rad_s
            elapsed = now - self._action_start["t"]
            twist = Twist()
            if elapsed < duration:
                twist.angular.z = math.copysign(a.speed_rad_s, a.angle_rad)
            self.cmd_pub.publish(twist)
            done = elapsed >= duration + a.pause_s
        elif isinstance(a, DriveForward):
            done = self._drive_forward(a, now)
        elif isinstance(a, DriveTo):
            gx, gy = a.waypoints[-1]
            if self._goal_outcome == "failed":  # Nav2 aborted or refused the goal
                self._action, self._plan, self._goal_outcome = None, [], None
                self._set_plan(self.navigator.on_goal_failed(now, self.estimator.belief()))
                return
            done = math.hypot(b.mean[0] - gx, b.mean[1] - gy) <= self.goal_tolerance or \
                self._goal_outcome == "succeeded"
        if done:
            self._action = None
            if not self._plan:
                plan = self.navigator.on_done(now, self.estimator.belief())
                self._set_plan(plan or [])

    def _drive_forward(self, a: DriveForward, now: float) -> bool:
        """Gathering evidence without a map goal: turn to ``explore_direction`` of the lidar fan, then follow it."""
        st = self._action_start
        odom = self._last_odom[0] if self._last_odom else None
        if odom is None:
            return now - st["t"] > 5.0
        if "open" not in st:
            st["open"] = 0.0
            if self._scan is not None and a.explore:
                fan = np.linspace(-math.pi, math.pi, 16, endpoint=False)
                clear = np.array([self._clearance(x, 0.15) for x in fan])
                st["open"] = explore_direction(fan, np.where(np.isfinite(clear), clear, 12.0))
            st["yaw0"], st["xy0"] = odom.yaw, (odom.x, odom.y)
        twist = Twist()
        turned = (odom.yaw - st["yaw0"] + math.pi) % (2 * math.pi) - math.pi
        if not st.get("turned") and abs(st["open"] - turned) > 0.05:
            twist.angular.z = float(np.clip(2.0 * (st["open"] - turned), -1.5, 1.5))
            self.cmd_pub.publish(twist)
            return now - st["t"] > 30.0
        if not st.get("turned"):
            st["turned"], st["xy0"] = True, (odom.x, odom.y)
        travelled = math.hypot(odom.x - st["xy0"][0], odom.y - st["xy0"][1])
        ahead = self._clearance(0.0)
        if travelled >= a.distance_m or ahead < 0.45 or now - st["t"] > 4 * a.distance_m / 0.2 + 30:
            self.cmd_pub.publish(Twist())
            return True
        twist.linear.x = float(min(0.3, 0.5 * ahead))
        left, right = self._clearance(math.pi / 3), self._clearance(-math.pi / 3)
        if a.explore and math.isfinite(left) and math.isfinite(right):
            twist.angular.z = float(np.clip(0.8 * (min(left, 2.0) - min(right, 2.0)), -0.6, 0.6))
        self.cmd_pub.publish(twist)
        return False

    def _navigate_to_pose_client(self):
        """Nav2's NavigateToPose action when nav2_msgs is importable (the robot); else None: goals go to goal_pose."""
        try:
            from nav2_msgs.action import NavigateToPose  # nav2_msgs: on the robot, not on PyPI
            from rclpy.action import ActionClient  # rclpy.action: only with nav2_msgs
        except ImportError:
            return None
        return ActionClient(self, NavigateToPose, "navigate_to_pose")

    def _send_goal(self, a: DriveTo) -> None:
        msg = PoseStamped()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = a.waypoints[-1]
        set_yaw(msg.pose.orientation, a.yaw)
        self._goal_outcome = None
        if self._nav2 is None or not self._nav2.server_is_ready():
            self.goal_pub.publish(msg)  # bt_navigator listens here; arrival is read from our estimate
            return
        from nav2_msgs.action import NavigateToPose  # nav2_msgs: on the robot only

        goal = NavigateToPose.Goal()
        goal.pose = msg
        self._nav2.send_goal_async(goal).add_done_callback(self._on_goal_response)

    def _on_goal_response(self, future) -> None:
        handle = future.result()
        if handle is None or not handle.accepted:
            self._goal_outcome = "failed"
            return
        self._goal_handle = handle
        handle.get_result_async().add_done_callback(self._on_goal_result)

    def _on_goal_result(self, future) -> None:
        from action_msgs.msg import GoalStatus  # action_msgs: only with nav2_msgs

        result = future.result()
        if result is not None and self._goal_handle is not None:
            self._goal_outcome = "succeeded" if result.status == GoalStatus.STATUS_SUCCEEDED else "failed"
        self._goal_handle = None

    def _cancel_goal(self) -> None:
        if self._goal_handle is not None:
            self._goal_handle.cancel_goal_async()
            self._goal_handle = None
        self._goal_outcome = None

    # -- outputs --------------------------------------------------------------------------------------
    def _pose_msg(self, b) -> PoseWithCovarianceStamped:
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(b.mean[0]), float(b.mean[1])
        set_yaw(msg.pose.pose.orientation, float(b.mean[2]))
        cov = np.zeros((6, 6))
        cov[np.ix_([0, 1, 5], [0, 1, 5])] = b.covariance
        msg.pose.covariance = [float(v) for v in cov.ravel()]
        return msg

    def _publish_belief(self, b, signs: SignAssociation | None = None) -> None:
        self.pose_pub.publish(self._pose_msg(b))
        d = b.as_dict()
        d["state"] = self.navigator.state.value
        d["node_probability"] = round(b.node_probability(), 4)
        if signs is not None:  # after a sighting: which sign it is (what the navigator acts on)
            key = [s.key for s in self.navigator.map.signs]
            d["signs"] = {key[k]: round(p, 4) for k, p in signs.probability.items() if p >= 1e-3}
            d["signs_at_node"] = {key[k]: round(p, 4) for k, p in signs.at_node.items() if p >= 1e-3}
        self.belief_pub.publish(String(data=json.dumps(d)))
        if b.converged and not self._published_relocalised:
            msg = self._pose_msg(b)
            self._own_initialposes.add((msg.header.stamp.sec, msg.header.stamp.nanosec))
            self.initialpose_pub.publish(msg)  # so that Nav2's AMCL follows
            self._published_relocalised = True

    def _publish_particles(self) -> None:
        poses = getattr(self.estimator, "poses", None)
        if poses is None:
            return
        msg = PoseArray()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.get_clock().now().to_msg()
        for x, y, yaw in poses[:: max(1, len(poses) // 500)]:
            pose = Pose()
            pose.position.x, pose.position.y = float(x), float(y)
            set_yaw(pose.orientation, float(yaw))
            msg.poses.append(pose)
        self.particles_pub.publish(msg)


def main(args=None) -> None:
    """Runs until the mission ends (STOP, or given up); the process then exits cleanly."""
    def finished(node: NavigatorNode) -> bool:
        if node.navigator.finished:
            node.get_logger().info(f"mission ended: {node.navigator.stop_reason or node.navigator.state.value}")
            return True
        return False

    run_node(NavigatorNode, args, finished)
