"""The experiment engine: rows depend on (seed, cell, trial) only, survive interruptions, and resume."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sim.engine import WANTED_WORKER_SETTINGS, RunStats, read_parts, run_cells
from sim.mission import untimed
from sim.scenario import load_scenario
from sim.trials import Cell

REPO = Path(__file__).resolve().parents[2]


def small_cell(policy="active", max_time=60.0) -> Cell:
    s = load_scenario("kidnap")
    s = dataclasses.replace(s, map="grid3", max_time_s=max_time)
    return Cell(s, ("pf",), (policy,), baseline=True)


def comparable(rows):
    return [untimed(r) for r in rows]


def test_in_process_and_two_local_workers_give_the_same_rows(tmp_path):
    cells = {"a": small_cell("active"), "b": small_cell("passive")}
    here = run_cells(cells, 3, 5, 0, tmp_path / "here", workers=1, progress=False)
    stats = RunStats()
    there = run_cells(cells, 3, 5, 0, tmp_path / "there", workers=2, progress=False, stats=stats)
    assert comparable(here) == comparable(there)
    assert len(here) == 2 * 3 * 2  # cells x trials x (ours, the original)
    assert stats.backend.startswith("LocalCluster") and stats.dashboard
    assert stats.worker_settings == WANTED_WORKER_SETTINGS  # no profiler or 20 ms tick, arrays from the heap
    assert 0.0 <= stats.scheduler_overhead_pct < 50.0  # (tiny trials: the overhead share of a real run is bench's)


def test_a_rerun_resumes_and_matches_an_uninterrupted_run(tmp_path):
    cells = {"a": small_cell()}
    first = run_cells(cells, 2, 7, 0, tmp_path / "run", workers=1, progress=False)
    stats = RunStats()
    resumed = run_cells(cells, 4, 7, 0, tmp_path / "run", workers=1, progress=False, stats=stats)
    fresh = run_cells(cells, 4, 7, 0, tmp_path / "fresh", workers=1, progress=False)
    assert stats.rows_resumed == len(first) == 4
    assert comparable(resumed) == comparable(fresh)


def test_another_experiment_in_the_same_folder_is_refused_unless_forced(tmp_path):
    from qrnav_prob.errors import QrnavError

    run_cells({"a": small_cell()}, 1, 1, 0, tmp_path, workers=1, progress=False)
    with pytest.raises(QrnavError, match="holds another experiment"):
        run_cells({"a": small_cell("passive")}, 1, 1, 0, tmp_path, workers=1, progress=False)
    rows = run_cells({"a": small_cell("passive")}, 1, 1, 0, tmp_path, workers=1, progress=False, force=True)
    assert {r["policy"] for r in rows if r["navigator"] == "ours"} == {"passive"}


def test_a_killed_worker_has_its_batches_rerun_with_the_same_rows(tmp_path):
    """Two workers of a cluster this test owns; one is killed while batches run: the rows are those in-process."""
    from dask.distributed import Client, LocalCluster

    cells = {"a": small_cell(max_time=90.0)}
    want = run_cells(cells, 6, 11, 0, tmp_path / "here", workers=1, progress=False)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=50)
    client = Client(cluster)
    try:
        pids = list(client.run(os.getpid).values())
        result: dict = {}
        thread = threading.Thread(target=lambda: result.setdefault(
            "rows", run_cells(cells, 6, 11, 0, tmp_path / "there", workers=2, scheduler=cluster.scheduler_address,
                              progress=False)))
        thread.start()
        deadline = time.monotonic() + 120
        while not list((tmp_path / "there" / "parts").glob("*.jsonl")) and time.monotonic() < deadline:
            time.sleep(0.05)
        os.kill(pids[0], signal.SIGKILL)  # mid-run: its batch in flight is lost and rerun elsewhere
        thread.join(300)
        assert not thread.is_alive()
    finally:
        client.close()
        cluster.close()
    assert comparable(result["rows"]) == comparable(want)


def test_ctrl_c_keeps_the_finished_rows_and_the_same_command_resumes(tmp_path):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("trials: 6\nseed: 3\nbase: {max_time: 60, no_baseline: true}\ngrid:\n  map: [grid3]\n"
                     "  policy: [active, passive]\n")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "qrnav_prob.cli", "experiment", "sweep", str(sweep), "--out", str(out), "--workers",
           "1", "--json"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while len(list((out / "parts").glob("*.jsonl"))) < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr[-2000:]
    kept = sum(len(v) for v in read_parts(out).values())
    assert kept >= 1 and "the same command resumes" in stderr
    assert (out / "summary.json").is_file()  # rewritten consistent with what is on disk
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    last = json.loads(done.stdout.strip().splitlines()[-1])
    assert last["resumed_rows"] == kept and last["rows"] == 12 and last["cells"] == 2
    fresh = subprocess.run([*cmd[:-5], "--out", str(tmp_path / "fresh"), "--workers", "1", "--json"], cwd=REPO,
                           capture_output=True, text=True, timeout=600)
    assert fresh.returncode == 0, fresh.stderr[-2000:]
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    fresh_rows = [json.loads(line) for line in (tmp_path / "fresh" / "trials.jsonl").read_text().splitlines()]
    assert comparable(rows) == comparable(fresh_rows)


def test_rows_carry_the_installation_that_computed_them(tmp_path):
    import numpy as np

    from sim.provenance import environment_digest

    stats = RunStats()
    rows = run_cells({"a": small_cell()}, 1, 3, 0, tmp_path, workers=1, progress=False, stats=stats)
    assert rows and {r["environment"] for r in rows} == {environment_digest()}
    assert stats.row_environments == [environment_digest()]
    assert stats.environment["packages"]["numpy"] == np.__version__
    recorded = json.loads((tmp_path / "experiment.json").read_text())["environment"]
    assert recorded["digest"] == environment_digest() and recorded["packages"]["gtsam"]


def test_resuming_rows_of_another_installation_keeps_them_and_says_so(tmp_path, capsys):
    from sim.provenance import environment_digest

    run_cells({"a": small_cell()}, 1, 3, 0, tmp_path, workers=1, progress=False)
    for part in (tmp_path / "parts").glob("*.jsonl"):  # as if another numpy had computed them
        rows = [dict(json.loads(line), environment="0ther1ns") for line in part.read_text().splitlines()]
        part.write_text("".join(json.dumps(r) + "\n" for r in rows))
    capsys.readouterr()
    stats = RunStats()
    rows = run_cells({"a": small_cell()}, 2, 3, 0, tmp_path, workers=1, progress=False, stats=stats)
    err = capsys.readouterr().err
    assert "rows of another installation (0ther1ns; this one " + environment_digest() in err, err
    assert [r["environment"] for r in rows if r["trial"] == 0] == ["0ther1ns"] * 2  # kept, not rerun
    assert stats.row_environments == sorted(["0ther1ns", environment_digest()])


def test_the_progress_line_counts_ours_apart_from_the_originals_failures(capsys):
    from sim.engine import _count_failures, _progress  # (the progress line's parts, not the engine's interface)

    stats = RunStats()
    _count_failures([{"navigator": "ours", "success": True}, {"navigator": "baseline", "success": False},
                     {"navigator": "baseline", "success": False}, {"navigator": "ours", "success": False},
                     {"navigator": "ours", "success": True, "outcome": "error: ValueError"}], stats)
    assert (stats.failures, stats.baseline_failures) == (2, 2)
    _progress(5, 10, 0.0, stats)
    assert "2 rows of ours not a success (2 of the original's)" in capsys.readouterr().err
