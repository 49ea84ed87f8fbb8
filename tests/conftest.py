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

from qrnav_prob.mapfile import load_map, parse_map  # noqa: E402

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


# A test map: a corridor A - B - C along +x (the map's north), 10 m apart. A and B each carry a GOBACK sign read by
# a robot arriving heading -x; C carries STOP for a robot arriving heading +x; B has no sign for arrivals heading +x.
CORRIDOR = {
    "name": "corridor", "frame": {"id": "map", "north": "+x", "east": "-y"},
    "arrival_sides": {"NORTH": "S", "EAST": "W", "SOUTH": "N", "WEST": "E"},
    "node_radius_m": 1.8, "stop_node": "C",
    "nodes": {"A": {"centre": [0.0, 0.0], "approach": {"N": [1.4, 0.0]}},
              "B": {"centre": [10.0, 0.0], "approach": {"S": [8.6, 0.0], "N": [11.4, 0.0]}},
              "C": {"centre": [20.0, 0.0], "approach": {"S": [18.6, 0.0]}}},
    "adjacency": [["A", "NORTH", "B"], ["B", "NORTH", "C"]],
    "corridors": [{"name": "row", "polygon": [[-2.2, -1.2], [22.2, -1.2], [22.2, 1.2], [-2.2, 1.2]]}],
    "signs": [{"node": "A", "side": "N", "payload": "GOBACK", "pose": [0.6, -0.6, 0.0], "size_m": 0.2},
              {"node": "B", "side": "N", "payload": "GOBACK", "pose": [10.6, -0.6, 0.0], "size_m": 0.2},
              {"node": "C", "side": "S", "payload": "STOP", "pose": [19.4, -0.6, 180.0], "size_m": 0.2}],
}


@pytest.fixture
def corridor_data():
    """The corridor test map as a plain dict, for tests that change it."""
    import copy

    return copy.deepcopy(CORRIDOR)


@pytest.fixture(scope="session")
def corridor():
    return parse_map(CORRIDOR, "corridor (test map)")
