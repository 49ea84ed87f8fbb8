"""sim_bridge: the simulated world as a ROS 2 robot (and as Nav2 for goal_pose), in real time or faster.

Publishes like a TurtleBot4: `/clock` (nodes run with use_sim_time), `odom`
(nav_msgs/Odometry, best effort as the Create 3 publishes it, the drifting
wheel odometry), `scan` (LaserScan in `rplidar_link`, mounted turned 90
degrees as the TurtleBot4's), rendered camera frames on the camera profile's
topic (sensor_msgs/Image, bgr8), `kidnap_status` (std_msgs/Bool, best
effort), and `sim/truth` (String JSON, for tests). Obeys `cmd_vel` and plays
Nav2 for `goal_pose`: the core executor drives to it on the navigator's own
estimate (`qrnav/pose`), never on the truth; a goal at the robot's estimated
pose is a stop plan. Injects one kidnap: lifted at `kidnap_at_s`, put down
`lift_s` later at `put_down`. With `wait_for_subscribers` (default) the
world's clock starts once something listens on odom and the camera topic.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass

import cv2
import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CompressedImage, Image, LaserScan
from std_msgs.msg import Bool, String

from qrnav_prob.config import require
from qrnav_prob.errors import ConfigError
from qrnav_prob.headings import Heading
from qrnav_prob.mapfile import load_map
from qrnav_prob.navigation.actions import DriveTo
from qrnav_prob.navigation.executor import Executor
from qrnav_prob.perception.render import CameraRenderer, degradation_for
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.records import Pose2D
from qrnav_prob.ros import params
from qrnav_prob.ros.conversions import set_yaw, yaw_of
from qrnav_prob.ros.runner import exit_node, run_node
from qrnav_prob.settings import Settings, param

from .world import SimWorld, WorldConfig, placed_signs

SCAN_FRAME = "rplidar_link"
JPEG_QUALITY = 90
SCAN_FRAME_YAW = math.pi / 2  # the TurtleBot4's lidar is mounted turned 90 degrees from base_link


@dataclass(frozen=True)
class BridgeConfig(Settings):
    map: str = param("diem", "a built-in map or a map file")
    seed: int = param(1, "the world's seed", lo=0, hi=2**31 - 1)
    speed: float = param(4.0, "simulated seconds per wall second", lo=0.1, hi=50.0)
    start_node: str = param("A", "the start node")
    start_heading: str = param("WEST", "the start arrival heading", choices=("NORTH", "EAST", "SOUTH", "WEST"))
    kidnap_at_s: float = param(-1.0, "lift at this simulated time (-1: never)", unit="s", lo=-1.0)
    lift_s: float = param(4.0, "held up this long", unit="s", lo=0.0, hi=600.0)
    put_down: tuple[float, ...] = param((0.0, 0.0, 0.0), "where it is put down: [x, y, yaw rad]")
    camera_profile: str = param("vga", "the simulated camera (a shipped profile or a YAML file)")
    camera_hz: float = param(5.0, "frames per simulated second", unit="Hz", lo=0.1, hi=30.0)
    obstacles: bool = param(False, "three static obstacles")
    wait_for_subscribers: bool = param(True, "the clock starts once odom and the camera topic have listeners")
    lockstep: bool = param(True, "after a frame, hold the clock until the camera node reports it on sightings: "
                                 "a loaded machine slows the world instead of dropping frames")
    lockstep_timeout_s: float = param(2.0, "... but at most this long (wall time) per frame", unit="s", lo=0.0,
                                      hi=60.0)
    lockstep_resend_s: float = param(0.3, "... sending the frame again after this long without a report (a "
                                          "best-effort image can be lost)", unit="s", lo=0.01, hi=60.0)

    def check(self):
        require("sim_bridge", "put_down", self.put_down, len(self.put_down) == 3, "[x, y, yaw]")


class SimBridge(Node):
    def __init__(self, context=None, **overrides):
        super().__init__("qrnav_sim_bridge", context=context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        self.cfg = params.read(self, BridgeConfig(), params.declare(self, BridgeConfig()))
        self.model = load_map(self.cfg.map)
        if self.cfg.start_node not in self.model.nodes:
            raise ConfigError("parameter start_node", f"'{self.cfg.start_node}' is not a node of {self.model.name}")
        heading = Heading[self.cfg.start_heading]
        x, y = self.model.approach_point(self.cfg.start_node, heading) if self.model.has_approach(
            self.cfg.start_node, heading) else self.model.nodes[self.cfg.start_node].centre
        self.profile = load_camera_profile(self.cfg.camera_profile)
        world_cfg = WorldConfig(camera="render", camera_profile=self.profile.name,
                                static_obstacles=3 if self.cfg.obstacles else 0, moving_obstacles=0)
        self.world = SimWorld(self.model, world_cfg, np.random.default_rng(self.cfg.seed),
                              (x, y, self.model.heading_yaw(heading)))
        signs_as_placed = placed_signs(self.model, world_cfg, np.random.default_rng([self.cfg.seed, 5]))
        self.renderer = CameraRenderer.for_profile(signs_as_placed, self.profile)
        self.nav2 = Executor()  # plays Nav2 for goal_pose: the core executor, on the navigator's estimate
        self.phase = "before"
        self.cmd = (0.0, 0.0)
        self.estimate: np.ndarray | None = None
        self._next_frame = 0.0
        self.wait_for_subscribers = self.cfg.wait_for_subscribers
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.odom_pub = self.create_publisher(Odometry, "odom", qos_profile_sensor_data)
        self.image_pub = self.create_publisher(Image, self.profile.image_topic, qos_profile_sensor_data)
        self.compressed_pub = self.create_publisher(CompressedImage, self.profile.image_topic + "/compressed",
                                                    qos_profile_sensor_data)
        self.kidnap_pub = self.create_publisher(Bool, "kidnap_status", qos_profile_sensor_data)
        self.truth_pub = self.create_publisher(String, "sim/truth", 5)
        self.scan_pub = self.create_publisher(LaserScan, "scan", qos_profile_sensor_data)
        self.create_subscription(Twist, "cmd_vel", self._on_cmd, 10)
        self.create_subscription(PoseStamped, "goal_pose", self._on_goal, 10)
        self._awaiting: float | None = None  # wall time a frame went out, until the camera reports it
        self._sent: tuple | None = None  # (when the awaited frame was last sent, raw, compressed)
        self.sightings_sub = self.create_subscription(String, "sightings", self._on_sightings, 10)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(PoseWithCovarianceStamped, "qrnav/pose", self._on_estimate, latched)
        self.create_timer(self.world.cfg.dt_s / self.cfg.speed, self._step)  # wall-clock timer

    def _on_cmd(self, msg: Twist) -> None:
        v, w = msg.linear.x, msg.angular.z
        if not (math.isfinite(v) and math.isfinite(w)):
            self.get_logger().warning(f"cmd_vel: ({v}, {w}) is not finite; ignored")
            return
        self.cmd = (float(v), float(w))

    def _on_goal(self, msg: PoseStamped) -> None:
        g = msg.pose
        if not all(math.isfinite(v) for v in (g.position.x, g.position.y)):
            self.get_logger().warning("goal_pose: not finite; ignored")
            return
        self.nav2.set_plan([DriveTo(((g.position.x, g.position.y),), yaw_of(g.orientation), "", "")])

    def _on_sightings(self, msg: String) -> None:
        self._awaiting = None

    def _on_estimate(self, msg: PoseWithCovarianceStamped) -> None:
        p = msg.pose.pose
        self.estimate = np.array([p.position.x, p.position.y, yaw_of(p.orientation)])

    def _step(self) -> None:
        w = self.world
        if self.wait_for_subscribers:  # the world's clock starts once the robot stack listens
            if self.odom_pub.get_subscription_count() == 0 or self._image_listeners() == 0:
                self.clock_pub.publish(Clock(clock=self._stamp(w.t)))
                return
            self.wait_for_subscribers = False
        if self._awaiting is not None:
            now = time.monotonic()
            if now - self._awaiting < self.cfg.lockstep_timeout_s:
                if self._sent is not None and now - self._sent[0] >= self.cfg.lockstep_resend_s:
                    self._send(self._sent[1], self._sent[2])
                return  # the world waits for the camera's report of the last frame
            self._awaiting = None
        self._kidnap(w)
        if self.nav2.status == "running":
            c = self.nav2.step(w.t, Pose2D(*w.odom.pose), self.estimate if self.estimate is not None else w.pose,
                               w.scan())
            v, om = c.v, c.w
        else:
            v, om = self.cmd
        inc = w.step(v, om)
        stamp = self._stamp(w.t)
        self.clock_pub.publish(Clock(clock=stamp))
        if inc is not None:
            self._publish_odom(stamp)
        if w.scan_due():
            self._publish_scan(stamp)
        if w.t + 1e-9 >= self._next_frame:
            self._next_frame = w.t + 1.0 / self.cfg.camera_hz
            if not w.lifted:
                self._publish_frame(stamp)
                if self.cfg.lockstep and self.sightings_sub.get_publisher_count() > 0:
                    self._awaiting = time.monotonic()
            self._publish_truth()

    def _kidnap(self, w: SimWorld) -> None:
        if self.cfg.kidnap_at_s >= 0 and self.phase == "before" and w.t >= self.cfg.kidnap_at_s:
            self.phase = "lifted"
            w.lift()
            self.nav2.cancel()
            self.kidnap_pub.publish(Bool(data=True))
        elif self.phase == "lifted" and w.t >= self.cfg.kidnap_at_s + self.cfg.lift_s:
            self.phase = "after"
            w.put_down(self.cfg.put_down)
            self.kidnap_pub.publish(Bool(data=False))

    def _publish_odom(self, stamp) -> None:
        w = self.world
        o = Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = stamp, "odom", "base_link"
        o.pose.pose.position.x, o.pose.pose.position.y = float(w.odom.pose[0]), float(w.odom.pose[1])
        set_yaw(o.pose.pose.orientation, float(w.odom.pose[2]))
        self.odom_pub.publish(o)

    def _publish_scan(self, stamp) -> None:
        """The lidar's scan in its own frame: beam angles as the lidar measures them (base_link minus 90 deg)."""
        s = self.world.scan()
        msg = LaserScan(angle_min=float(s.angle_min - SCAN_FRAME_YAW), angle_max=float(
            s.angle_min - SCAN_FRAME_YAW + s.angle_increment * (len(s.ranges) - 1)),
            angle_increment=float(s.angle_increment), range_min=0.05, range_max=float(s.max_range_m))
        msg.header.stamp, msg.header.frame_id = stamp, SCAN_FRAME
        msg.ranges = [float(r) if r < s.max_range_m else math.inf for r in s.ranges]
        self.scan_pub.publish(msg)

    def _publish_frame(self, stamp) -> None:
        w = self.world
        frame = self.renderer.render(w.pose, w.rng, degradation_for(self.profile, w.angular_speed), w.discs())
        h, wd = frame.shape[:2]
        img = Image(height=h, width=wd, encoding="bgr8", step=3 * wd, data=frame.tobytes()) \
            if self.image_pub.get_subscription_count() else None
        jpeg = None
        if self.compressed_pub.get_subscription_count():  # image_transport's compressed: a JPEG, ~1/10 the bytes
            jpeg = CompressedImage(format="bgr8; jpeg compressed bgr8",
                                   data=cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])[1]
                                   .tobytes())
        for msg in (img, jpeg):
            if msg is not None:
                msg.header.stamp = stamp
        self._send(img, jpeg)

    def _send(self, img, jpeg) -> None:
        for pub, msg in ((self.image_pub, img), (self.compressed_pub, jpeg)):
            if msg is not None:
                pub.publish(msg)
        self._sent = (time.monotonic(), img, jpeg)

    def _image_listeners(self) -> int:
        return self.image_pub.get_subscription_count() + self.compressed_pub.get_subscription_count()

    def _publish_truth(self) -> None:
        w = self.world
        s = int(self.model.state_index(*w.pose[:, None])[0])
        node, heading = (self.model.state_name(s)[0], self.model.state_name(s)[1].name) if s >= 0 else (None, None)
        self.truth_pub.publish(String(data=json.dumps({"t": w.t, "pose": [float(v) for v in w.pose], "node": node,
                                                       "heading": heading, "phase": self.phase,
                                                       "collisions": w.collisions, "cmd": list(self.cmd)})))

    @staticmethod
    def _stamp(t: float):
        return Time(sec=int(t), nanosec=int((t - math.floor(t)) * 1e9))


def main(args=None) -> None:
    exit_node(run_node(SimBridge, args))
