"""The navigator node's belief outputs: pose, localisation state, belief, particles, markers and the pose
forwarded to Nav2's AMCL. Apart from the node so the node is its inputs and its mission."""

from __future__ import annotations

import json

import numpy as np
from geometry_msgs.msg import Pose, PoseArray, PoseWithCovarianceStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from .conversions import belief_covariance, covariance_6x6, set_yaw, top_hypotheses, weighted_resample

LATCHED = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST, depth=1)
RELIABLE = QoSProfile(depth=10)
MAX_PARTICLES_SHOWN = 500


class BeliefOutputs:
    """What the node says about its belief. ``node`` is the NavigatorNode: its stack, configs and pause flag
    are read at each publish (parameters may change them)."""

    def __init__(self, node, seed: int):
        self.node = node
        self._rng = np.random.default_rng(seed)
        self.pose_pub = node.create_publisher(PoseWithCovarianceStamped, "qrnav/pose", LATCHED)
        self.localisation_pub = node.create_publisher(String, "qrnav/localisation", LATCHED)
        self.belief_pub = node.create_publisher(String, "qrnav/belief", RELIABLE)
        self.particles_pub = node.create_publisher(PoseArray, "qrnav/particles", RELIABLE)
        self.initialpose_pub = node.create_publisher(PoseWithCovarianceStamped, "initialpose", RELIABLE)
        self.markers = _markers(node)
        self._own_initialposes: set[tuple[int, int]] = set()
        self.forwarded = False  # the pose went to AMCL, and nothing contradicted it since

    def is_own(self, msg: PoseWithCovarianceStamped) -> bool:
        """Whether an initialpose heard is the one this node published for AMCL."""
        return (msg.header.stamp.sec, msg.header.stamp.nanosec) in self._own_initialposes

    def pose_msg(self, mean, cov) -> PoseWithCovarianceStamped:
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = self.node.cfg.frame_id
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(mean[0]), float(mean[1])
        set_yaw(msg.pose.pose.orientation, float(mean[2]))
        msg.pose.covariance = covariance_6x6(cov)
        return msg

    def localisation(self):
        """(belief, LOST | LOCALISING | LOCALISED, why)."""
        stack = self.node.stack
        b = stack.belief()
        threshold = self.node.robot_cfg.navigator.confidence_threshold
        if stack.estimator.lifted:
            return b, "LOST", "lifted: odometry is not trusted until put down"
        if b.global_uncertainty:
            return b, "LOST", "no sign read since the belief went global"
        if b.probability >= threshold and b.converged:
            return b, "LOCALISED", f"{b.node}/{b.heading} at p {b.probability:.3f} >= {threshold}"
        return b, "LOCALISING", f"best {b.node}/{b.heading} at p {b.probability:.3f} < {threshold}"

    def publish_localisation(self) -> None:
        stack = self.node.stack
        b, state, reason = self.localisation()
        poses, weights = stack.estimator.weighted_poses()
        mean, cov = belief_covariance(poses, weights)
        self.pose_pub.publish(self.pose_msg(mean, cov))
        self.localisation_pub.publish(String(data=json.dumps({
            "state": state, "probability": round(float(b.probability), 4), "node": b.node, "heading": b.heading,
            "node_probability": round(b.node_probability(), 4),
            "top": top_hypotheses(b), "reason": reason, "contradictions": stack.estimator.contradictions,
            "mission": stack.navigator.state.value, "paused": self.node.paused})))
        if state == "LOCALISED" and self.node.cfg.forward_to_amcl and not self.forwarded:
            msg = self.pose_msg(b.mean, b.covariance)
            self._own_initialposes.add((msg.header.stamp.sec, msg.header.stamp.nanosec))
            self.initialpose_pub.publish(msg)  # sure, and not contradicted since: Nav2's AMCL may follow
            self.forwarded = True
        if self.markers is not None:
            self.markers.publish(b)

    def publish_belief(self, signs) -> None:
        stack = self.node.stack
        b = stack.belief()
        d = b.as_dict()
        d["state"] = stack.navigator.state.value
        d["node_probability"] = round(b.node_probability(), 4)
        d["transitions"] = len(stack.navigator.transitions)  # executed so far: a client sees which belief decided
        if signs is not None:  # after a sighting: which sign it is (what the navigator acts on)
            keys = [s.key for s in self.node.model.signs]
            d["signs"] = {keys[k]: round(p, 4) for k, p in signs.probability.items() if p >= 1e-3}
            d["signs_at_node"] = {keys[k]: round(p, 4) for k, p in signs.at_node.items() if p >= 1e-3}
        self.belief_pub.publish(String(data=json.dumps(d)))

    def publish_particles(self) -> None:
        poses, weights = self.node.stack.estimator.weighted_poses()
        msg = PoseArray()
        msg.header.frame_id = self.node.cfg.frame_id
        msg.header.stamp = self.node.get_clock().now().to_msg()
        for x, y, yaw in weighted_resample(poses, weights, min(MAX_PARTICLES_SHOWN, len(poses)), self._rng):
            pose = Pose()
            pose.position.x, pose.position.y = float(x), float(y)
            set_yaw(pose.orientation, float(yaw))
            msg.poses.append(pose)
        self.particles_pub.publish(msg)


def _markers(node):
    try:
        from .markers import Markers  # visualization_msgs: optional (ros-visualization-msgs)
    except ImportError:
        return None
    return Markers(node)
