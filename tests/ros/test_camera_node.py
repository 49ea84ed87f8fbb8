"""The camera node over real DDS (rclpy from the PyPI Kilted wheels, Fast DDS, localhost only)."""

import io
import json
import math
import struct
import time
import zlib

import cv2
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from qrnav_prob.bench.perception import bench_world  # noqa: E402
from qrnav_prob.perception.render import CameraRenderer  # noqa: E402
from qrnav_prob.profiles.camera import load_camera_profile  # noqa: E402
from qrnav_prob.ros.camera_node import CameraNode  # noqa: E402

VGA = load_camera_profile("vga")


def image_msg(frame):
    h, w = frame.shape[:2]
    return Image(height=h, width=w, encoding="bgr8", step=3 * w, data=frame.tobytes())


def spin_until(executor, cond, timeout=15.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not cond():
        executor.spin_once(timeout_sec=0.05)
    return cond()


def setup(graph, name, **params):
    params.setdefault("camera.profile", "vga")
    cam = CameraNode(context=graph, **params)
    peer = rclpy.create_node(name, context=graph)
    ex = SingleThreadedExecutor(context=graph)
    ex.add_node(cam)
    ex.add_node(peer)
    return cam, peer, ex


def teardown(cam, peer, ex):
    ex.shutdown()
    cam.destroy_node()
    peer.destroy_node()


def frame_of(payload, distance=1.2):
    return CameraRenderer.for_profile(bench_world(payload), VGA).render((0.9 - distance, 0.0, 0.0))


def test_a_rendered_sign_becomes_a_command(graph):
    cam, peer, ex = setup(graph, "qrnav_test_peer", **{"camera.debounce.consensus_frames": 2})
    got = []
    peer.create_subscription(String, "command", lambda m: got.append(m.data), 10)
    pub = peer.create_publisher(Image, cam.topic, rclpy.qos.qos_profile_sensor_data)
    frame = frame_of("LEFT")
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
    end = time.monotonic() + 20
    while time.monotonic() < end and "LEFT" not in got:
        pub.publish(image_msg(frame))
        spin_until(ex, lambda: "LEFT" in got, 0.2)
    assert "LEFT" in got
    # garbage frames: dropped with a warning, the node keeps running and reads the next good frame
    got.clear()
    bad = cam.frames_bad
    for msg in (Image(height=480, width=640, encoding="bgr8", step=1920, data=b"\0" * 100),
                Image(height=4, width=4, encoding="yuv422", step=8, data=b"\0" * 32),
                Image(height=20, width=20, encoding="mono8", step=20, data=b"\0" * 400),  # under 32 px
                Image(height=1, width=4000, encoding="mono8", step=4000, data=b"\0" * 4000)):
        pub.publish(msg)
        spin_until(ex, lambda: False, 0.3)
    assert cam.frames_bad >= bad + 3
    frame2 = frame_of("RIGHT")
    end = time.monotonic() + 20
    while time.monotonic() < end and "RIGHT" not in got:
        pub.publish(image_msg(frame2))
        spin_until(ex, lambda: "RIGHT" in got, 0.2)
    assert got[-1] == "RIGHT"
    teardown(cam, peer, ex)


def _png_header_only(width: int, height: int) -> bytes:
    """A tiny PNG that declares width x height (a decompression bomb's header)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    raw = zlib.compress(b"\0" * 1000)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)) + \
        chunk(b"IDAT", raw) + chunk(b"IEND", b"")


def test_a_compressed_bomb_is_refused_before_decoding(graph):
    """Hostile input 4: a 0.37 MB PNG of 20000 x 20000 took the node to 4.8 GB and left it deaf for 20 s."""
    import psutil

    cam, peer, ex = setup(graph, "qrnav_test_bomb", compressed=True)
    pub = peer.create_publisher(CompressedImage, cam.topic + "/compressed", rclpy.qos.qos_profile_sensor_data)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
    rss0 = psutil.Process().memory_info().rss
    msg = CompressedImage(format="png", data=_png_header_only(20000, 20000))
    t0 = time.monotonic()
    pub.publish(msg)
    assert spin_until(ex, lambda: cam.frames_bad >= 1, 5)
    assert time.monotonic() - t0 < 3.0 and psutil.Process().memory_info().rss - rss0 < 200e6
    # a real JPEG still goes through
    import cv2

    ok, jpg = cv2.imencode(".jpg", frame_of("STOP", 1.0))
    got = []
    peer.create_subscription(String, "sightings", lambda m: got.append(json.loads(m.data)), 10)
    end = time.monotonic() + 10
    while time.monotonic() < end and not any(s["sightings"] for s in got):
        pub.publish(CompressedImage(format="jpeg", data=io.BytesIO(jpg.tobytes()).getvalue()))
        spin_until(ex, lambda: False, 0.2)
    assert any(z["payload"] == "STOP" for s in got for z in s["sightings"])
    assert all(isinstance(s["payloads"], list) for s in got)  # what was decoded, for negative information
    assert any("STOP" in s["payloads"] for s in got)
    teardown(cam, peer, ex)


def test_a_burst_of_frames_is_dropped_not_queued_and_reported(graph):
    cam, peer, ex = setup(graph, "qrnav_test_burst", **{"camera.process_hz": 10.0})
    status = []
    peer.create_subscription(String, "qrnav/camera_status", lambda m: status.append(json.loads(m.data)), 10)
    pub = peer.create_publisher(Image, cam.topic, rclpy.qos.qos_profile_sensor_data)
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
    assert spin_until(ex, lambda: status and status[-1]["dropped"] > 0, 3)
    assert status[-1]["dropped"] + status[-1]["decoded"] <= status[-1]["frames_in"]
    teardown(cam, peer, ex)


def test_parameters_are_applied_or_refused(graph):
    """Hostile input 11: sign_size_m 0.20 -> 0.40 left ranges unchanged; hfov 200 and repeat_window_s -5 accepted."""
    cam, peer, ex = setup(graph, "qrnav_test_params")
    got = []
    peer.create_subscription(String, "sightings", lambda m: got.append(json.loads(m.data)), 10)
    pub = peer.create_publisher(Image, cam.topic, rclpy.qos.qos_profile_sensor_data)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0)
    frame = frame_of("GOBACK", 1.5)

    def a_range():
        got.clear()
        end = time.monotonic() + 10
        while time.monotonic() < end:
            pub.publish(image_msg(frame))
            spin_until(ex, lambda: any(s["sightings"] for s in got), 0.2)
            found = [z["range_m"] for s in got for z in s["sightings"]]
            if found:
                return found[-1]
        raise AssertionError("no sighting")

    r1 = a_range()
    assert all(r.successful for r in cam.set_parameters([Parameter("camera.sign_size_m", value=0.40)]))
    assert a_range() == pytest.approx(2 * r1, rel=0.02)  # the same pixels, a code twice the size: twice as far
    for name, value in (("camera.debounce.repeat_window_s", -5.0), ("camera.process_hz", 0.0 - 1.0),
                        ("camera.sign_size_m", float("nan")), ("camera.profile", "tb4-preview"),
                        ("image_topic", "/x")):
        r = cam.set_parameters([Parameter(name, value=value)])[0]
        assert not r.successful, (name, value)
    assert all(r.successful for r in cam.set_parameters([Parameter("camera.process_hz", value=5.0)]))
    assert cam.process_hz == 5.0
    d = cam.describe_parameters(["camera.sign_size_m", "camera.profile", "camera.reader_threads"])
    assert d[0].description and not d[0].read_only and d[1].read_only and d[2].read_only
    assert cv2.getNumThreads() == 1  # camera.reader_threads' default: the robot's budget is CPU
    teardown(cam, peer, ex)
