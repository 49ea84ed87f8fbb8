"""camera_node: frames in, sign commands out (`command`, debounced as the original) and sightings.

Thin: it turns Image / CompressedImage messages into arrays, hands them to the
core (SignReader, geometry, CommandDebouncer) and publishes what the core
says. Frames are decoded in a timer, latest frame wins: a burst never grows a
queue. Bad frames are dropped with a warning naming the topic and the problem.
Published:
- `command` (std_msgs/String): a canonical payload or NOSIGNAL, debounced.
- `sightings` (std_msgs/String, JSON): every sign read in a frame, with range, bearing, sign yaw and noise,
  for the localiser: {"stamp": s, "sightings": [{"payload", "range_m", "bearing_rad", "sign_yaw_rad",
  "yaw_ambiguous", "range_sigma_m", "bearing_sigma_rad", "sign_yaw_sigma_rad"}]}.
"""

from __future__ import annotations

import json
import math

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import String

from ..errors import InputError
from ..perception.debounce import CommandDebouncer, DebounceConfig
from ..perception.decode import SignReader
from ..perception.geometry import sighting_from_corners
from ..profiles.camera import CameraIntrinsics
from .images import compressed_to_bgr, image_to_bgr
from .runner import run_node


class CameraNode(Node):
    def __init__(self, context=None, **overrides):
        super().__init__("qrnav_camera", context=context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        self.declare_parameter("image_topic", "/oakd/rgb/preview/image_raw")
        self.declare_parameter("compressed", False)
        self.declare_parameter("sign_size_m", 0.20)
        self.declare_parameter("hfov_deg", 69.0)
        self.declare_parameter("repeat_window_s", 15.0)
        self.declare_parameter("nosignal_hold_s", 3.0)
        self.declare_parameter("consensus_frames", 2)
        self.declare_parameter("process_hz", 15.0)
        p = self.get_parameter
        self.sign_size = float(p("sign_size_m").value)
        if not (self.sign_size > 0 and math.isfinite(self.sign_size)):
            raise InputError("parameter sign_size_m", f"must be > 0, got {self.sign_size}")
        self.hfov = float(p("hfov_deg").value)
        self.debouncer = CommandDebouncer(DebounceConfig(float(p("repeat_window_s").value),
                                                         float(p("nosignal_hold_s").value),
                                                         int(p("consensus_frames").value)))
        self.reader = SignReader()
        self.topic = str(p("image_topic").value)
        self._latest = None
        self.frames_in = 0
        self.frames_decoded = 0
        if bool(p("compressed").value):
            self.create_subscription(CompressedImage, self.topic + "/compressed" if not self.topic.endswith(
                "compressed") else self.topic, self._on_compressed, qos_profile_sensor_data)
        else:
            self.create_subscription(Image, self.topic, self._on_image, qos_profile_sensor_data)
        self.command_pub = self.create_publisher(String, "command", QoSProfile(depth=10))
        self.sightings_pub = self.create_publisher(String, "sightings", QoSProfile(depth=10))
        self.create_timer(1.0 / float(p("process_hz").value), self._process)
        self.add_on_set_parameters_callback(self._validate)

    def _validate(self, params):
        for prm in params:
            if prm.name in ("sign_size_m", "hfov_deg", "process_hz") and not (
                    isinstance(prm.value, int | float) and math.isfinite(prm.value) and prm.value > 0):
                return SetParametersResult(successful=False, reason=f"{prm.name} must be a positive number")
            if prm.name == "consensus_frames" and (not isinstance(prm.value, int) or prm.value < 1):
                return SetParametersResult(successful=False, reason="consensus_frames must be an integer >= 1")
        return SetParametersResult(successful=True)

    def _on_image(self, msg: Image) -> None:
        self.frames_in += 1
        self._latest = ("raw", msg)  # latest frame wins

    def _on_compressed(self, msg: CompressedImage) -> None:
        self.frames_in += 1
        self._latest = ("compressed", msg)

    def _process(self) -> None:
        if self._latest is None:
            return
        kind, msg = self._latest
        self._latest = None
        try:
            if kind == "raw":
                frame = image_to_bgr(msg.encoding, msg.height, msg.width, msg.step, msg.data, self.topic)
            else:
                frame = compressed_to_bgr(msg.format, msg.data, self.topic)
        except InputError as exc:
            self.get_logger().warning(f"dropped a frame: {exc}")
            return
        self.frames_decoded += 1
        found = self.reader.decode(frame)
        h, w = frame.shape[:2]
        k = CameraIntrinsics(w, h, self.hfov)
        t = self.get_clock().now().nanoseconds * 1e-9  # sim time under use_sim_time
        out = []
        for det in found:
            z = sighting_from_corners(det.text, det.corners, k, self.sign_size, stamp=t)
            if z is not None:
                out.append({"payload": z.payload, "range_m": z.range_m, "bearing_rad": z.bearing_rad,
                            "sign_yaw_rad": z.sign_yaw_rad, "yaw_ambiguous": z.yaw_ambiguous,
                            "range_sigma_m": z.range_sigma_m, "bearing_sigma_rad": z.bearing_sigma_rad,
                            "sign_yaw_sigma_rad": z.sign_yaw_sigma_rad})
        # every frame read is reported, an empty list included: the navigator watches this for a silent camera
        self.sightings_pub.publish(String(data=json.dumps({"stamp": t, "sightings": out})))
        text = self.debouncer.step(t, [d.text for d in found])
        if text is not None:
            self.command_pub.publish(String(data=text))


def main(args=None) -> None:
    run_node(CameraNode, args)
