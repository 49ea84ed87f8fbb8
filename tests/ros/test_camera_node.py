"""The camera node over real DDS (rclpy from the PyPI Kilted wheels, Fast DDS, localhost only)."""

import math
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from qrnav_prob.bench.perception import bench_world  # noqa: E402
from qrnav_prob.perception.render import CameraRenderer  # noqa: E402
from qrnav_prob.profiles.camera import CameraIntrinsics  # noqa: E402
from qrnav_prob.ros.camera_node import CameraNode  # noqa: E402

OAKD_RGB = CameraIntrinsics(640, 480, 69.0)  # the 640x480 stream these tests were written for


def image_msg(frame):
    h, w = frame.shape[:2]
    return Image(height=h, width=w, encoding="bgr8", step=3 * w, data=frame.tobytes())


def spin_until(executor, cond, timeout=15.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not cond():
        executor.spin_once(timeout_sec=0.05)
    return cond()


def test_a_rendered_sign_becomes_a_command(graph):
    cam = CameraNode(context=graph, consensus_frames=2)
    peer = rclpy.create_node("qrnav_test_peer", context=graph)
    got = []
    peer.create_subscription(String, "command", lambda m: got.append(m.data), 10)
    pub = peer.create_publisher(Image, "/oakd/rgb/preview/image_raw", rclpy.qos.qos_profile_sensor_data)
    ex = SingleThreadedExecutor(context=graph)
    ex.add_node(cam)
    ex.add_node(peer)
    world = bench_world("LEFT")
    frame = CameraRenderer(world, OAKD_RGB).render((0.9 - 1.2, 0.0, 0.0))
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
    end = time.monotonic() + 20
    while time.monotonic() < end and "LEFT" not in got:
        pub.publish(image_msg(frame))
        spin_until(ex, lambda: "LEFT" in got, 0.2)
    assert "LEFT" in got
    # garbage frames: dropped with a warning, the node keeps running and reads the next good frame
    got.clear()
    pub.publish(Image(height=480, width=640, encoding="bgr8", step=1920, data=b"\0" * 100))
    pub.publish(Image(height=4, width=4, encoding="yuv422", step=8, data=b"\0" * 32))
    spin_until(ex, lambda: False, 0.5)
    frame2 = CameraRenderer(bench_world("RIGHT"), OAKD_RGB).render((0.9 - 1.2, 0.0, 0.0))
    end = time.monotonic() + 20
    while time.monotonic() < end and "RIGHT" not in got:
        pub.publish(image_msg(frame2))
        spin_until(ex, lambda: "RIGHT" in got, 0.2)
    assert got[-1] == "RIGHT"
    ex.shutdown()
    cam.destroy_node()
    peer.destroy_node()


def test_a_burst_of_frames_does_not_queue(graph):
    cam = CameraNode(context=graph, process_hz=10.0)
    peer = rclpy.create_node("qrnav_test_burst", context=graph)
    pub = peer.create_publisher(Image, "/oakd/rgb/preview/image_raw", rclpy.qos.qos_profile_sensor_data)
    ex = SingleThreadedExecutor(context=graph)
    ex.add_node(cam)
    ex.add_node(peer)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
    msg = image_msg(np.zeros((480, 640, 3), np.uint8))
    t0 = time.monotonic()
    for _ in range(100):  # 100 frames a second for a second
        pub.publish(msg)
        spin_until(ex, lambda: False, 0.01)
    spin_until(ex, lambda: False, 0.3)
    elapsed = time.monotonic() - t0
    assert cam.frames_in >= 20
    assert cam.frames_decoded <= math.ceil(elapsed * 10) + 2 < cam.frames_in  # latest frame wins
    assert cam._latest is None or cam.frames_decoded > 0
    ex.shutdown()
    cam.destroy_node()
    peer.destroy_node()
