"""camera_node: frames in, sign commands out (`command`, debounced as the original) and sightings.

Thin: it turns Image / CompressedImage messages into arrays and hands them to the core's frame pipeline
(reader, geometry) and debouncer, with the camera profile's field of view. A frame budget: at most
``camera.process_hz`` frames a second are decoded (the profile's rate by default), the latest frame wins, and
frames that arrive faster are dropped, not queued; `qrnav/camera_status` reports them. Bad frames (wrong
encoding, truncated, under 32 px, over ``camera.max_pixels``) are dropped with a warning naming the topic.
Published:
- `command` (std_msgs/String): a canonical payload or NOSIGNAL, debounced.
- `sightings` (std_msgs/String, JSON): every sign read in a frame, with range, bearing, sign yaw and noise, for the
  localiser, an empty list for a frame with none: {"stamp": s, "sightings": [{"payload", "range_m", "bearing_rad",
  "sign_yaw_rad", "yaw_ambiguous", "range_sigma_m", "bearing_sigma_rad", "sign_yaw_sigma_rad"}]}.
- `qrnav/camera_status` (std_msgs/String, JSON): frames in, decoded, dropped, bad, decode time, at status_hz.
"""

from __future__ import annotations

import json
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import String

from ..errors import InputError
from ..perception.debounce import CommandDebouncer
from ..perception.geometry import NoiseModel
from ..perception.pipeline import FrameReader
from ..profiles.camera import load_camera_profile
from ..robot.config import CameraConfig
from . import params
from .conversions import sightings_json, stamp_seconds
from .images import compressed_to_bgr, image_to_bgr
from .node_config import CameraNodeConfig
from .runner import exit_node, run_node


class CameraNode(Node):
    def __init__(self, context=None, **overrides):
        super().__init__("qrnav_camera", context=context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        self._declared_node = params.declare(self, CameraNodeConfig())
        self._declared_camera = params.declare(self, CameraConfig(), prefix="camera.")
        self.cfg = params.read(self, CameraNodeConfig(), self._declared_node)
        self.camera_cfg = params.read(self, CameraConfig(), self._declared_camera, prefix="camera.")
        self.profile = load_camera_profile(self.camera_cfg.profile)
        self.reader = FrameReader(self.profile.hfov_deg, self.camera_cfg.sign_size_m,
                                  NoiseModel.for_profile(self.profile.name),
                                  opencv_threads=self.camera_cfg.reader_threads)
        self.debouncer = CommandDebouncer(self.camera_cfg.debounce)
        self.topic = self.cfg.image_topic or self.profile.image_topic
        self._latest = None
        self._decoded_stamp = -float("inf")  # the stamp of the last frame decoded: the budget's spacing
        self.frames_in = self.frames_decoded = self.frames_dropped = self.frames_bad = 0
        self._decode_ms: list[float] = []
        self._size_warned = False
        if self.cfg.compressed:
            topic = self.topic if self.topic.endswith("compressed") else self.topic + "/compressed"
            self.create_subscription(CompressedImage, topic, self._on_compressed, qos_profile_sensor_data)
        else:
            self.create_subscription(Image, self.topic, self._on_image, qos_profile_sensor_data)
        self.command_pub = self.create_publisher(String, "command", QoSProfile(depth=10))
        self.sightings_pub = self.create_publisher(String, "sightings", QoSProfile(depth=10))
        self.status_pub = self.create_publisher(String, "qrnav/camera_status", QoSProfile(depth=5))
        self._timer = self.create_timer(1.0 / self.process_hz, self._process)
        self.create_timer(1.0 / self.cfg.status_hz, self._publish_status)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    @property
    def process_hz(self) -> float:
        return self.camera_cfg.process_hz or self.profile.process_hz

    def _on_set_parameters(self, changes):
        leaves = {leaf.path: leaf for leaf in self._declared_camera}
        node_leaves = {leaf.path: leaf for leaf in self._declared_node}
        for prm in changes:
            if prm.name in node_leaves:
                return SetParametersResult(successful=False, reason=f"{prm.name} is read at start: restart the node")
        cfg, why = params.check_change(self.camera_cfg, leaves, changes, prefix="camera.")
        if cfg is None:
            return SetParametersResult(successful=False, reason=why)
        old_hz = self.process_hz
        self.camera_cfg = cfg
        self.reader.sign_size_m = cfg.sign_size_m  # applied at once: the next frame's ranges use it
        if cfg.debounce != self.debouncer.cfg:
            self.debouncer = CommandDebouncer(cfg.debounce)
        if self.process_hz != old_hz:
            self._timer.cancel()
            self._timer = self.create_timer(1.0 / self.process_hz, self._process)
        return SetParametersResult(successful=True)

    def _on_image(self, msg: Image) -> None:
        self._arrived(("raw", msg))

    def _on_compressed(self, msg: CompressedImage) -> None:
        self._arrived(("compressed", msg))

    def _arrived(self, item) -> None:
        self.frames_in += 1
        if self._latest is not None:
            self.frames_dropped += 1  # the budget: the previous one was never decoded
        self._latest = item  # latest frame wins
        stamp = stamp_seconds(item[1].header.stamp) or self._now()
        if stamp - self._decoded_stamp >= 0.999 / self.process_hz:
            self._process()  # within the budget: at once (the timer takes what arrives faster than it)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9  # sim time under use_sim_time

    def _process(self) -> None:
        if self._latest is None:
            return
        kind, msg = self._latest
        self._latest = None
        self._decoded_stamp = stamp_seconds(msg.header.stamp) or self._now()
        limit = self.camera_cfg.max_pixels
        try:
            if kind == "raw":
                frame = image_to_bgr(msg.encoding, msg.height, msg.width, msg.step, msg.data, self.topic, limit)
            else:
                frame = compressed_to_bgr(msg.format, msg.data, self.topic, limit)
        except InputError as exc:
            self.frames_bad += 1
            self.get_logger().warning(f"dropped a frame: {exc}")
            return
        self._check_size(frame)
        t = self._now()
        t0 = time.perf_counter()
        try:
            reading = self.reader.read(frame, t)
        except Exception as exc:  # noqa: BLE001 (one frame must not stop the camera)
            self.frames_bad += 1
            self.get_logger().warning(f"{self.topic}: could not read a frame ({type(exc).__name__}: {exc}); dropped")
            return
        self._decode_ms = (self._decode_ms + [(time.perf_counter() - t0) * 1e3])[-200:]
        self.frames_decoded += 1
        # every frame read is reported, an empty list included: the navigator watches this for a silent camera
        self.sightings_pub.publish(String(data=sightings_json(t, reading.sightings, reading.payloads)))
        text = self.debouncer.step(t, reading.payloads)
        if text is not None:
            self.command_pub.publish(String(data=text))

    def _check_size(self, frame: np.ndarray) -> None:
        h, w = frame.shape[:2]
        if (w, h) != (self.profile.width, self.profile.height) and not self._size_warned:
            self._size_warned = True
            self.get_logger().warning(f"{self.topic}: frames are {w}x{h}, camera profile '{self.profile.name}' "
                                      f"says {self.profile.width}x{self.profile.height}: ranges assume its "
                                      f"{self.profile.hfov_deg} deg field of view")

    def _publish_status(self) -> None:
        ms = np.array(self._decode_ms) if self._decode_ms else np.zeros(1)
        self.status_pub.publish(String(data=json.dumps({
            "profile": self.profile.name, "process_hz": self.process_hz, "frames_in": self.frames_in,
            "decoded": self.frames_decoded, "dropped": self.frames_dropped, "bad": self.frames_bad,
            "decode_ms_median": round(float(np.median(ms)), 2),
            "decode_ms_p95": round(float(np.percentile(ms, 95)), 2)})))


def main(args=None) -> None:
    exit_node(run_node(CameraNode, args))
