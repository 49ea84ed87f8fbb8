"""sim_bridge: the `sim` world as a ROS 2 robot and Nav2, in real time or faster.

Publishes `/clock` (nodes run with use_sim_time), `odom` (nav_msgs/Odometry,
the drifting wheel odometry), rendered camera frames on
`/oakd/rgb/preview/image_raw` (sensor_msgs/Image, bgr8), `kidnap_status`
(std_msgs/Bool, best effort, keep last 1) and `sim/truth` (String JSON, for
tests). Obeys `cmd_vel` and plays Nav2 for `goal_pose`, steering with the
navigator's own estimate (`qrnav/pose`), never with the truth. Injects one
kidnap: lifted at `kidnap_at_s`, put down `lift_s` later at `put_down`.
With `wait_for_subscribers` (default) the world's clock starts only once
something listens on odom and the camera topic.
"""

from __future__ import annotations

import json
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, LaserScan
from std_msgs.msg import Bool, String

from qrnav_prob.headings import Heading
from qrnav_prob.mapfile import load_map
from qrnav_prob.navigation.actions import DriveTo
from qrnav_prob.ros.navigator_node import KIDNAP_QOS, set_yaw, yaw_of
from qrnav_prob.ros.runner import run_node

from .executor import GoalExecutor
from .world import SimWorld, WorldConfig


class SimBridge(Node):
    def __init__(self, context=None, **overrides):
        super().__init__("qrnav_sim_bridge", context=context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        defaults = {"map": "diem", "seed": 1, "speed": 4.0, "start_node": "A", "start_heading": "WEST",
                    "kidnap_at_s": -1.0, "lift_s": 4.0, "put_down": [0.0, 0.0, 0.0], "camera_hz": 5.0,
                    "obstacles": False, "wait_for_subscribers": True}
        for name, value in defaults.items():
            self.declare_parameter(name, value)
        p = {name: self.get_parameter(name).value for name in defaults}
        self.model = load_map(p["map"])
        heading = Heading[str(p["start_heading"]).upper()]
        x, y = self.model.approach_point(p["start_node"], heading)
        cfg = WorldConfig(camera="render", camera_hz=float(p["camera_hz"]),
                          static_obstacles=3 if p["obstacles"] else 0, moving_obstacles=0)
        self.world = SimWorld(self.model, cfg, np.random.default_rng(int(p["seed"])),
                              (x, y, self.model.heading_yaw(heading)))
        self.executor_ = GoalExecutor(self.world)
        self.speed = float(p["speed"])
        self.kidnap_at = float(p["kidnap_at_s"])
        self.lift_s = float(p["lift_s"])
        self.put_down = [float(v) for v in p["put_down"]]
        self.wait_for_subscribers = bool(p["wait_for_subscribers"])
        self.phase = "before"
        self.cmd = (0.0, 0.0)
        self.estimate: np.ndarray | None = None
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.odom_pub = self.create_publisher(Odometry, "odom", 20)
        self.image_pub = self.create_publisher(Image, "/oakd/rgb/preview/image_raw", 2)
        self.kidnap_pub = self.create_publisher(Bool, "kidnap_status", KIDNAP_QOS)
        self.truth_pub = self.create_publisher(String, "sim/truth", 5)
        self.scan_pub = self.create_publisher(LaserScan, "scan", 5)
        self.create_subscription(Twist, "cmd_vel", self._on_cmd, 10)
        self.create_subscription(PoseStamped, "goal_pose", self._on_goal, 10)
        self.create_subscription(PoseWithCovarianceStamped, "qrnav/pose", self._on_estimate, 10)
        self.create_timer(self.world.cfg.dt_s / self.speed, self._step)  # wall-clock timer

    def _on_cmd(self, msg: Twist) -> None:
        self.cmd = (msg.linear.x, msg.angular.z)

    def _on_goal(self, msg: PoseStamped) -> None:
        g = msg.pose
        self.executor_.set_plan([DriveTo(((g.position.x, g.position.y),), yaw_of(g.orientation), "", "")])

    def _on_estimate(self, msg: PoseWithCovarianceStamped) -> None:
        p = msg.pose.pose
        self.estimate = np.array([p.position.x, p.position.y, yaw_of(p.orientation)])

    def _step(self) -> None:
        w = self.world
        if self.wait_for_subscribers:  # the world's clock starts once the robot stack listens
            if self.odom_pub.get_subscription_count() == 0 or self.image_pub.get_subscription_count() == 0:
                self.clock_pub.publish(Clock(clock=self._stamp(w.t)))
                return
            self.wait_for_subscribers = False
        if self.kidnap_at >= 0 and self.phase == "before" and w.t >= self.kidnap_at:
            self.phase = "lifted"
            w.lift()
            self.executor_.cancel()
            self.kidnap_pub.publish(Bool(data=True))
        elif self.phase == "lifted" and w.t >= self.kidnap_at + self.lift_s:
            self.phase = "after"
            w.put_down(self.put_down)
            self.kidnap_pub.publish(Bool(data=False))
        if self.executor_.current is not None or self.executor_.queue:
            v, om = self.executor_.step(self.estimate if self.estimate is not None else w.pose)
        else:
            v, om = self.cmd
        inc = w.step(v, om)
        stamp = self._stamp(w.t)
        self.clock_pub.publish(Clock(clock=stamp))
        if inc is not None:
            o = Odometry()
            o.header.stamp, o.header.frame_id, o.child_frame_id = stamp, "odom", "base_link"
            o.pose.pose.position.x, o.pose.pose.position.y = float(w.odom.pose[0]), float(w.odom.pose[1])
            set_yaw(o.pose.pose.orientation, float(w.odom.pose[2]))
            self.odom_pub.publish(o)
        if w.camera_due():
            scan = LaserScan(angle_min=-math.pi, angle_max=math.pi, angle_increment=2 * math.pi / 72,
                             range_min=0.05, range_max=12.0)
            scan.header.stamp, scan.header.frame_id = stamp, "base_link"
            scan.ranges = [float(w.clearance(-math.pi + k * 2 * math.pi / 72, 12.0)) for k in range(72)]
            self.scan_pub.publish(scan)
            frame = w.renderer.render(w.pose, w.rng, w.degradation)
            h, wd = frame.shape[:2]
            img = Image(height=h, width=wd, encoding="bgr8", step=3 * wd, data=frame.tobytes())
            img.header.stamp = stamp
            self.image_pub.publish(img)
            s = int(self.model.state_index(*w.pose[:, None])[0])
            node, heading = (self.model.state_name(s)[0], self.model.state_name(s)[1].name) if s >= 0 else (None, None)
            self.truth_pub.publish(String(data=json.dumps({"t": w.t, "pose": [float(v) for v in w.pose],
                                                           "node": node, "heading": heading, "phase": self.phase,
                                                           "collisions": w.collisions})))

    @staticmethod
    def _stamp(t: float):
        return Time(sec=int(t), nanosec=int((t - math.floor(t)) * 1e9))


def main(args=None) -> None:
    run_node(SimBridge, args)
