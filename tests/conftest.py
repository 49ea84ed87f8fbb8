"""Shared fixtures. DDS stays on this machine: every test process gets a unique domain."""

from __future__ import annotations

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_LOCALHOST_ONLY"] = "1"
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
import yaml  # noqa: E402

from qrnav_prob.mapfile import load_map  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
MAPS = REPO / "maps"


@pytest.fixture(scope="session")
def diem():
    return load_map(MAPS / "diem.yaml")


@pytest.fixture(scope="session")
def grid3():
    return load_map(MAPS / "grid3.yaml")


@pytest.fixture(params=["diem", "grid3"], scope="session")
def any_map(request):
    return load_map(MAPS / f"{request.param}.yaml")


@pytest.fixture
def diem_data():
    """The DIEM map as a plain dict, for tests that break it."""
    return yaml.safe_load((MAPS / "diem.yaml").read_text())
