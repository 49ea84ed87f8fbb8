import json
import subprocess
import sys

import pytest

from qrnav_prob.headings import Heading
from sim.mission import KidnapPlan, oracle_end, run_trial


@pytest.mark.parametrize("map_name, start, put_down", [
    ("diem", ("A", Heading.SOUTH), (16.0, -6.0, 1.2)),
    ("grid3", ("G", Heading.WEST), (10.0, 13.0, 0.3)),
])
def test_a_kidnapped_mission_ends_where_the_signs_lead(request, map_name, start, put_down):
    model = request.getfixturevalue(map_name)
    ours = run_trial(model, 3, start, KidnapPlan(40.0, 5.0, put_down))
    assert ours.kidnapped and ours.oracle_node == oracle_end(model, put_down) == model.stop_node
    assert ours.success, ours.row()
    assert ours.wrong_transitions == 0 and ours.relocalise_s is not None


def test_seeded_trials_are_identical(grid3):
    a = run_trial(grid3, 5, ("B", Heading.EAST), KidnapPlan(30.0, 4.0, (10.0, 14.0, 2.0))).row()
    b = run_trial(grid3, 5, ("B", Heading.EAST), KidnapPlan(30.0, 4.0, (10.0, 14.0, 2.0))).row()
    a.pop("cpu_s"), b.pop("cpu_s"), a.pop("update_ms_median"), b.pop("update_ms_median")
    a.pop("update_cpu_ms_median"), b.pop("update_cpu_ms_median")
    assert a == b


def qrnav(*args):
    return subprocess.run([sys.executable, "-m", "qrnav_prob.cli", *args], capture_output=True, text=True,
                          timeout=600)


def test_experiment_smoke(tmp_path):
    out = tmp_path / "exp"
    r = qrnav("experiment", "kidnap", "--map", "grid3", "--trials", "2", "--seed", "4", "--workers", "2",
              "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    for key in ("success_rate", "baseline_success_rate", "wrong_transitions", "median_relocalise_s"):
        assert key in summary
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert len(rows) == 4 and {r["navigator"] for r in rows} == {"ours", "baseline"}
    assert (out / "trials.csv").exists() and (out / "relocalise_time.png").stat().st_size > 5000
    assert (out / "trajectory_trial0.png").stat().st_size > 5000


def test_a_trial_reruns_alone_with_its_seed(tmp_path):
    """--first-trial I --trials 1 is trial I of a longer run: the same plan, the same outcome."""
    runs = {}
    for name, extra in (("all", ["--trials", "2"]), ("alone", ["--trials", "1", "--first-trial", "1"])):
        r = qrnav("experiment", "kidnap", "--map", "grid3", "--seed", "4", "--workers", "1", "--no-baseline",
                  "--out", str(tmp_path / name), *extra)
        assert r.returncode == 0, r.stderr
        runs[name] = [json.loads(line) for line in (tmp_path / name / "trials.jsonl").read_text().splitlines()]
    alone, = runs["alone"]
    again = next(row for row in runs["all"] if row["trial"] == 1)
    for key in ("cpu_s", "update_ms_median", "update_cpu_ms_median"):
        alone.pop(key), again.pop(key)
    assert alone == again


def test_experiment_compares_estimators_on_the_same_trials(tmp_path):
    out = tmp_path / "cmp"
    r = qrnav("experiment", "kidnap", "--map", "grid3", "--trials", "2", "--seed", "4", "--workers", "2",
              "--estimator", "pf,fg", "--no-baseline", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    assert "qrnav_prob (pf)" in r.stdout and "qrnav_prob (fg)" in r.stdout and "update CPU" in r.stdout
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert set(summary["estimators"]) == {"pf", "fg"}
    for s in summary["estimators"].values():
        assert s["trials"] == 2 and s["update_cpu_ms_median"] > 0
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    by = {(row["trial"], row["estimator"]): row for row in rows}
    assert len(by) == 4 and all(by[(i, "pf")]["put_down"] == by[(i, "fg")]["put_down"] for i in range(2))


@pytest.mark.parametrize("args, what", [
    (["--map", "nowhere.yaml"], "no such file"), (["--trials", "0"], "--trials"),
    (["--estimator", "pf,kalman"], "--estimator"), (["--estimator", "pf,pf"], "--estimator"),
    (["--odometry-noise", "-1"], "--odometry-noise"), (["--out", "/proc/forbidden"], "--out"),
    (["--exact-cell", "0"], "--exact-cell"), (["--first-trial", "-3"], "--first-trial"),
])
def test_experiment_bad_arguments_exit_2(tmp_path, args, what):
    base = ["experiment", "kidnap", "--trials", "1", "--out", str(tmp_path / "o")]
    r = qrnav(*base, *args)
    assert r.returncode == 2 and what in r.stderr and len(r.stderr.strip().splitlines()) == 1
