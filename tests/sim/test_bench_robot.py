import argparse
import json

import pytest

from qrnav_prob.errors import QrnavError
from sim.bench import robot

STAGE_KEYS = ("reader", "estimator_predict", "estimator_update", "navigator", "executor")


def _run(times: float, rss: float, decoded: int = 40) -> dict:
    stages = {f"{s}_core_s_per_robot_s": 0.01 * times for s in STAGE_KEYS}
    return {"frames": 150, "frames_decoded": decoded, "peak_rss_mb": rss, "core_s_per_robot_s": 0.05 * times,
            **stages, "reader_median_ms": 2.0 * times, "reader_p95_ms": 5.0 * times,
            "baseline": {"loop_estimator": {"estimator_predict_core_s_per_robot_s": 0.2 * times,
                                            "estimator_update_core_s_per_robot_s": 0.1 * times},
                         "single_backend_reader": {"reader_median_ms": 1.5 * times, "frames_decoded": 30}},
            "estimator_speedup_vs_loop": 15.0}


def test_each_figure_is_its_best_replay_and_memory_its_worst():
    out = robot.best_of([_run(1.3, 200.0), _run(1.0, 230.0), _run(1.1, 210.0)])
    assert out["reader_median_ms"] == pytest.approx(2.0) and out["reader_p95_ms"] == pytest.approx(5.0)
    assert out["core_s_per_robot_s"] == pytest.approx(0.05) and out["peak_rss_mb"] == 230.0
    assert out["baseline"]["single_backend_reader"]["reader_median_ms"] == pytest.approx(1.5)
    assert out["estimator_speedup_vs_loop"] == pytest.approx(15.0)  # (0.2 + 0.1) / (0.01 + 0.01), again


def test_replays_that_read_different_frames_are_refused():
    with pytest.raises(RuntimeError, match="frames_decoded"):
        robot.best_of([_run(1.0, 200.0, decoded=40), _run(1.0, 200.0, decoded=41)])


def test_the_bench_replays_a_short_mission_through_the_robot_code(capsys):
    """The shipped command end to end on 10 s of mission: the issue's keys, a figure per replay, the best kept."""
    args = argparse.Namespace(profile="tb4-720p", map="diem", seconds=10.0, seed=1, replays=2, json=True)
    assert robot.run(args) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("core_s_per_robot_s", "peak_rss_mb", "reader_median_ms", "reader_p95_ms", "baseline",
                *(f"{s}_core_s_per_robot_s" for s in STAGE_KEYS)):
        assert key in summary, key
    assert summary["replays"] == 2 and len(summary["reader_median_ms_per_replay"]) == 2
    assert summary["reader_median_ms"] == min(summary["reader_median_ms_per_replay"])
    assert summary["frames"] >= 140 and summary["frames_decoded"] > 0
    assert 0.0 < summary["core_s_per_robot_s"] < 1.0 and summary["peak_rss_mb"] > 50.0


def test_a_replay_count_out_of_range_is_refused():
    args = argparse.Namespace(profile="tb4-720p", map="diem", seconds=10.0, seed=1, replays=0, json=False)
    with pytest.raises(QrnavError, match="--replays"):
        robot.run(args)
