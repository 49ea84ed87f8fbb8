"""RViz markers: the map's signs (arrows, coloured by command, labelled) and the belief's top hypotheses."""

from __future__ import annotations

import math

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker, MarkerArray

from .conversions import set_yaw

COLOURS = {"STOP": (0.84, 0.15, 0.16), "STRAIGHTON": (1.0, 0.5, 0.05), "LEFT": (0.17, 0.63, 0.17),
           "RIGHT": (0.12, 0.47, 0.71), "GOBACK": (0.58, 0.4, 0.74)}


class Markers:
    def __init__(self, node):
        self.node = node
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.signs_pub = node.create_publisher(MarkerArray, "qrnav/markers/signs", qos)
        self.hypotheses_pub = node.create_publisher(MarkerArray, "qrnav/markers/hypotheses", QoSProfile(depth=2))
        self._publish_signs()

    def _marker(self, ns: str, i: int, kind: int) -> Marker:
        m = Marker()
        m.header.frame_id = self.node.cfg.frame_id
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.ns, m.id, m.type, m.action = ns, i, kind, Marker.ADD
        m.color.a = 1.0
        return m

    def _publish_signs(self) -> None:
        out = MarkerArray()
        for i, s in enumerate(self.node.model.signs):
            arrow = self._marker("signs", 2 * i, Marker.ARROW)
            arrow.pose.position.x, arrow.pose.position.y, arrow.pose.position.z = s.x, s.y, 0.35
            set_yaw(arrow.pose.orientation, s.yaw)
            arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.5, 0.08, 0.08
            arrow.color.r, arrow.color.g, arrow.color.b = COLOURS.get(s.command.value, (0.5, 0.5, 0.5))
            text = self._marker("sign_labels", 2 * i + 1, Marker.TEXT_VIEW_FACING)
            text.pose.position.x, text.pose.position.y, text.pose.position.z = s.x, s.y, 0.8
            text.scale.z = 0.3
            text.color.r = text.color.g = text.color.b = 0.1
            text.text = f"{s.key} {s.payload}"
            out.markers += [arrow, text]
        self.signs_pub.publish(out)

    def publish(self, belief) -> None:
        out = MarkerArray()
        order = sorted(range(len(belief.distribution)), key=lambda i: -belief.distribution[i])[:5]
        for rank, i in enumerate(order):
            p = float(belief.distribution[i])
            node, _ = belief.state_names[i].split("/")
            cx, cy = self.node.model.nodes[node].centre
            m = self._marker("hypotheses", rank, Marker.CYLINDER)
            m.pose.position.x, m.pose.position.y = cx, cy
            m.scale.x = m.scale.y = max(0.2, 2.0 * math.sqrt(p))
            m.scale.z = 0.05
            m.color.r, m.color.g, m.color.b, m.color.a = 0.9, 0.3, 0.1, 0.3 + 0.6 * p
            label = self._marker("hypothesis_labels", rank, Marker.TEXT_VIEW_FACING)
            label.pose.position.x, label.pose.position.y, label.pose.position.z = cx, cy, 1.2
            label.scale.z = 0.35
            label.color.r = label.color.g = label.color.b = 0.1
            label.text = f"{belief.state_names[i]} {p:.2f}"
            out.markers += [m, label]
        self.hypotheses_pub.publish(out)
