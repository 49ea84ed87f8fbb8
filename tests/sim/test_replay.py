"""Replays: MCAP files with ROS 2 schemas that the mcap reader opens, and their pictures."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from qrnav_prob.mapfile import load_map
from sim.mission import run_trial
from sim.replay import _DEFS, TOPICS, draw_replay, read_replay, ros_type, write_replay
from sim.scenario import load_scenario, plan_trial

SHARE = Path(__file__).resolve().parents[2] / ".venv" / "share"


@pytest.fixture(scope="module")
def replay_file(tmp_path_factory):
    model = load_map("grid3")
    scenario = dataclasses.replace(load_scenario("kidnap"), map="grid3", max_time_s=80.0)
    res = run_trial(model, scenario, plan_trial(model, scenario, 3, 0), record=True)
    path = tmp_path_factory.mktemp("replay") / "trial.mcap"
    return write_replay(path, model, res.replay), res


def test_the_replay_holds_every_topic_on_the_simulated_clock(replay_file):
    path, res = replay_file
    data = read_replay(path)
    assert set(data["topics"]) == set(TOPICS)
    assert data["schemas"] == {topic: ros_type(t) for topic, t in TOPICS.items()}
    counts = {k: len(v) for k, v in data["topics"].items()}
    ticks = len(res.replay["ticks"])
    assert counts["/map"] == counts["/signs"] == 1
    assert counts["/truth"] == counts["/estimate"] == counts["/clock"] == ticks > 100
    assert counts["/particles"] >= 40 and counts["/sightings"] == len(res.replay["readings"]) > 0
    times = [t for msgs in data["topics"].values() for t, _ in msgs]
    assert min(times) == 0.0 and res.sim_time_s - 1.0 <= max(times) <= res.sim_time_s + 0.5
    grid = data["topics"]["/map"][0][1]
    assert grid.info.width * grid.info.height == len(grid.data) and set(grid.data) <= {0, 100}
    estimate = data["topics"]["/estimate"][-1][1]
    assert len(estimate.pose.covariance) == 36


def test_the_picture_of_a_replay_is_drawn(replay_file, tmp_path):
    png = draw_replay(replay_file[0], tmp_path / "replay.png")
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.skipif(not SHARE.is_dir(), reason="the ROS 2 message definitions come with the [ros] extra's wheels")
@pytest.mark.parametrize("datatype", sorted(_DEFS))
def test_the_message_definitions_are_the_ros_ones(datatype):
    """Field for field what the installed ROS 2 packages define (comments and blank lines aside)."""
    pkg, name = datatype.split("/")
    installed = SHARE / pkg / "msg" / f"{name}.msg"
    lines = [re.sub(r"\s*#.*$", "", line).strip() for line in installed.read_text().splitlines()]
    fields = [" ".join(line.split()) for line in lines if line]
    assert fields == _DEFS[datatype].splitlines()


def test_a_file_that_is_not_a_replay_is_one_line(tmp_path):
    import argparse

    from qrnav_prob.errors import QrnavError
    from sim.replay import run

    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file")
    with pytest.raises(QrnavError, match="not an MCAP replay"):
        run(argparse.Namespace(file=str(bad), png=None))
    with pytest.raises(QrnavError, match="no such replay file"):
        run(argparse.Namespace(file=str(tmp_path / "missing.mcap"), png=None))
