"""rclpy fixtures: a fresh context per test, on this machine's DDS only (see tests/conftest.py)."""

import pytest

rclpy = pytest.importorskip("rclpy")


@pytest.fixture
def graph():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)
