"""How the executor's commands reach the robot: cmd_vel, Nav2's actions, or Nav2's goal_pose topic.

- Velocities go to ``cmd_vel`` (remap it to a twist_mux input to arbitrate
  with Nav2's controller and a joystick).
- With ``executor.motion: nav2`` and nav2_msgs importable (an apt ROS install),
  drive goals go to the ``navigate_to_pose`` action and looks, drives and
  back-offs to the behaviour server's ``spin``, ``drive_on_heading`` and
  ``backup`` actions, so that they pass Nav2's velocity smoother and collision
  monitor; a cancel cancels the running goal.
- Without nav2_msgs (``executor.motion: goal_pose``), drive goals are published
  on ``goal_pose`` for bt_navigator; arrival is read from the belief, and a
  cancel is a stop plan: a goal at the robot's estimated pose, which Nav2 (and
  the simulator's bridge) reach at once, with a zero Twist on ``cmd_vel``.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import PoseStamped, Twist

from ..navigation.executor import Behaviour, Command, NavGoal
from .conversions import set_yaw


def nav2_available() -> bool:
    try:
        import nav2_msgs.action  # noqa: F401  nav2_msgs: on the robot (apt), not on PyPI
    except ImportError:
        return False
    return True


class Motion:
    """Turns commands into messages and actions; reports Nav2's verdicts through ``on_result``."""

    def __init__(self, node, mode: str, frame_id: str, cmd_vel_topic: str, qos, on_result):
        self.node = node
        self.mode = mode
        self.frame_id = frame_id
        self.on_result = on_result
        self.cmd_pub = node.create_publisher(Twist, cmd_vel_topic, qos)
        self.goal_pub = node.create_publisher(PoseStamped, "goal_pose", qos)
        self._handle = None
        self._goal_pose: NavGoal | None = None  # the goal_pose goal waiting for arrival
        self._clients = self._action_clients() if mode == "nav2" else {}
        self.last_twist = (0.0, 0.0)

    def _action_clients(self) -> dict:
        from nav2_msgs.action import BackUp, DriveOnHeading, NavigateToPose, Spin  # nav2_msgs: on the robot only
        from rclpy.action import ActionClient  # rclpy.action: only with nav2_msgs

        return {"goal": ActionClient(self.node, NavigateToPose, "navigate_to_pose"),
                "spin": ActionClient(self.node, Spin, "spin"),
                "drive_on_heading": ActionClient(self.node, DriveOnHeading, "drive_on_heading"),
                "backup": ActionClient(self.node, BackUp, "backup")}

    # -- commands ---------------------------------------------------------------------------------
    def apply(self, cmd: Command, pose_estimate) -> None:
        if cmd.cancel:
            self.cancel(pose_estimate)
        if cmd.goal is not None:
            self._send_goal(cmd.goal)
        if cmd.behaviour is not None:
            self._send_behaviour(cmd.behaviour)
        if cmd.goal is None and cmd.behaviour is None and not self._remote_running():
            self.twist(cmd.v, cmd.w)

    def twist(self, v: float, w: float) -> None:
        msg = Twist()
        msg.linear.x, msg.angular.z = float(v), float(w)
        self.cmd_pub.publish(msg)
        self.last_twist = (float(v), float(w))

    def stop(self, pose_estimate) -> None:
        """Stop now: cancel what Nav2 runs (or publish the stop plan) and hold still."""
        self.cancel(pose_estimate)
        self.twist(0.0, 0.0)

    def cancel(self, pose_estimate) -> None:
        if self._handle is not None:
            self._handle.cancel_goal_async()
            self._handle = None
        if self._goal_pose is not None:
            self._goal_pose = None
            if pose_estimate is not None:  # the stop plan: a goal where the robot is
                self._publish_goal_pose(NavGoal(float(pose_estimate[0]), float(pose_estimate[1]),
                                                float(pose_estimate[2])))

    def _remote_running(self) -> bool:
        return self._handle is not None or self._goal_pose is not None

    # -- goals ------------------------------------------------------------------------------------
    def arrived(self, pose_estimate, tolerance_m: float) -> None:
        """The goal_pose path: arrival read from the belief."""
        g = self._goal_pose
        if g is not None and math.hypot(pose_estimate[0] - g.x, pose_estimate[1] - g.y) <= tolerance_m:
            self._goal_pose = None
            self.on_result(True)

    def _publish_goal_pose(self, goal: NavGoal) -> None:
        msg = PoseStamped()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = goal.x, goal.y
        set_yaw(msg.pose.orientation, goal.yaw)
        self.goal_pub.publish(msg)

    def _send_goal(self, goal: NavGoal) -> None:
        client = self._clients.get("goal")
        if client is None:
            self._goal_pose = goal
            self._publish_goal_pose(goal)
            return
        from nav2_msgs.action import NavigateToPose  # nav2_msgs: on the robot only

        g = NavigateToPose.Goal()
        g.pose.header.frame_id = self.frame_id
        g.pose.header.stamp = self.node.get_clock().now().to_msg()
        g.pose.pose.position.x, g.pose.pose.position.y = goal.x, goal.y
        set_yaw(g.pose.pose.orientation, goal.yaw)
        self._send(client, g)

    def _send_behaviour(self, b: Behaviour) -> None:
        client = self._clients.get(b.name)
        if client is None:  # (the executor asks for behaviours only in nav2 mode)
            self.on_result(False)
            return
        from nav2_msgs.action import BackUp, DriveOnHeading, Spin  # nav2_msgs: on the robot only

        if b.name == "spin":
            g = Spin.Goal()
            g.target_yaw = float(b.amount)
        else:
            g = (BackUp if b.name == "backup" else DriveOnHeading).Goal()
            g.target.x = float(b.amount) * (-1.0 if b.name == "backup" else 1.0)
            g.speed = float(b.speed)
        g.time_allowance = Duration(sec=int(30 + abs(b.amount) / max(b.speed, 0.05)))
        self._send(client, g)

    def _send(self, client, goal) -> None:
        if not client.server_is_ready():
            self.on_result(False)
            return
        client.send_goal_async(goal).add_done_callback(self._on_response)

    def _on_response(self, future) -> None:
        handle = future.result()
        if handle is None or not handle.accepted:
            self.on_result(False)
            return
        self._handle = handle
        handle.get_result_async().add_done_callback(self._on_result)

    def _on_result(self, future) -> None:
        from action_msgs.msg import GoalStatus  # action_msgs: only with nav2_msgs

        result = future.result()
        if self._handle is None:  # cancelled meanwhile
            return
        self._handle = None
        self.on_result(result is not None and result.status == GoalStatus.STATUS_SUCCEEDED)
