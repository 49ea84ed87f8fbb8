import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from qrnav_prob.headings import Heading
from qrnav_prob.navigation.decisions import Decision, Transition
from qrnav_prob.records import Sighting
from sim.camera import Reading
from sim.mission import TIMING_KEYS, run_trial
from sim.scenario import TrialPlan, load_scenario, plan_trial
from sim.scorer import Scorer, oracle_route
from sim.world import ROBOT_RADIUS_M, SimWorld, WorldConfig


@pytest.mark.parametrize("name", ["demo-diem", "demo-grid3"])
def test_a_kidnapped_mission_ends_where_the_signs_lead(request, name):
    scenario = load_scenario(name)
    model = request.getfixturevalue(scenario.map)
    plan = plan_trial(model, scenario, 3, 0)
    ours = run_trial(model, scenario, plan)
    row = ours.row()
    assert ours.kidnapped and ours.success, row
    assert ours.end_node == ours.oracle_node  # it ends where following the signs from the put-down leads
    assert row["wrong_transitions"] == 0 and row["relocalise_s"] is not None


def test_seeded_trials_are_identical(grid3):
    scenario = load_scenario("kidnap")
    scenario = dataclasses.replace(scenario, map="grid3", max_time_s=200.0)
    rows = []
    for _ in range(2):
        row = run_trial(grid3, scenario, plan_trial(grid3, scenario, 5, 1)).row()
        for key in TIMING_KEYS:
            row.pop(key)
        rows.append(row)
    assert rows[0] == rows[1]


def test_a_lift_comes_during_the_mission_at_its_share_of_the_route(grid3):
    """The yardstick: the robot is lifted once it has driven its share of the route still to drive."""
    scenario = dataclasses.replace(load_scenario("kidnap"), map="grid3", max_time_s=400.0)
    for i in range(3):
        plan = plan_trial(grid3, scenario, 11, i)
        row = run_trial(grid3, scenario, plan).row()
        start_pose = (*grid3.approach_point(*plan.start), grid3.heading_yaw(plan.start[1]))
        route = oracle_route(grid3, start_pose)[1]
        assert row["kidnapped"] and row["kidnaps"] == 1, row["outcome"]
        lifted_after = row["put_downs"][0]["distance0"]  # distance driven when put down (the lift's distance)
        assert lifted_after == pytest.approx(plan.kidnaps[0].share * route, abs=0.1)


def test_a_trial_that_ends_before_its_lift_is_counted_apart_and_never_as_a_recovery(grid3):
    from sim.experiment import summarise

    scenario = load_scenario("kidnap")
    scenario = dataclasses.replace(scenario, map="grid3", max_time_s=500.0)
    plan = plan_trial(grid3, scenario, 4, 0)
    plan.kidnaps[0].share = 50.0  # the lift would come after 50 routes' worth of driving: never
    row = run_trial(grid3, scenario, plan).row()
    assert not row["kidnapped"]
    s = summarise([row], "ours")
    assert s["kidnapped_trials"] == 0 and s["unkidnapped_trials"] == 1 and s["kidnapped_success_rate"] is None


# -- the scorer, on hand-made trials that must fail ---------------------------------------------------------
def _sign(model, key):
    return next(s for s in model.signs if s.key == key), [s.key for s in model.signs].index(key)


class _Nav:
    def __init__(self):
        self.transitions, self.decisions = [], []


def _scored(model, believed_key, true_keys, truth_pose, kind="transition", bearing=0.0):
    """One sure transition acting on ``believed_key`` (read at ``bearing``) while the camera truly read
    ``true_keys`` in that frame (one key, or (key, bearing) pairs)."""
    scorer = Scorer(model, 0.97)
    scorer.put_down(0.0, truth_pose, 0.0)
    believed, _ = _sign(model, believed_key)
    truly = [(true_keys, 0.0)] if isinstance(true_keys, str) else true_keys
    scorer.frame(5.0, [Reading(Sighting(believed.payload, 1.5, b, 0.05, 0.02), _sign(model, key)[1])
                       for key, b in truly])
    heading = model.heading_of_side(believed.side)
    nxt = model.next_state(believed.node, heading, believed.command)
    nav = _Nav()
    nav.transitions.append(Transition(5.0, believed.node, heading.name, believed.command.value,
                                      nxt[0] if nxt else None, nxt[1].name if nxt else None, 0.99, believed.key, 5.0,
                                      bearing))
    nav.decisions.append(Decision(5.0, kind, believed.node, heading.name, believed.key, 0.99, 5.0, bearing))
    scorer.navigator(nav, 5.0, truth_pose, 1.0)
    return scorer


def test_an_at_node_decision_is_judged_by_the_node_its_probability_is_of(grid3):
    """Sure of being at C: right wherever the true state's node is C, also just outside C's radius driving towards
    it (the navigator tests the radius on the belief's mean; the probability is of the state); wrong there facing
    away (the state is B, ahead), and at B."""
    cx, cy = grid3.nodes["C"].centre
    bx, by = grid3.nodes["B"].centre
    outside = cx - grid3.node_radius_m - 0.2
    verdicts = []
    for pose in [(cx - 0.5, cy, math.pi), (outside, cy, 0.0), (outside, cy, math.pi), (bx, by, math.pi)]:
        scorer, nav = Scorer(grid3, 0.97), _Nav()
        nav.decisions.append(Decision(5.0, "at_node", "C", None, None, 0.99))
        scorer.navigator(nav, 5.0, np.array(pose), 1.0)
        verdicts.append((scorer.sure_decisions, scorer.sure_right))
    assert verdicts == [(1, 1), (1, 1), (1, 0), (1, 0)]


def test_the_scorer_tells_two_signs_with_one_payload_in_a_frame_apart_by_bearing(grid3):
    """At E's west approach the camera reads E/W (left, 0.42 rad) and E/N (ahead, -0.1 rad), both STRAIGHTON,
    leading to different nodes: a transition is scored against the reading it was decided on."""
    pose = (*grid3.approach_point("E", Heading.EAST), 0.0)
    frame = [("E/W", 0.42), ("E/N", -0.1)]
    assert _scored(grid3, "E/W", frame, pose, bearing=0.42).wrong_transitions == 0
    assert _scored(grid3, "E/N", frame, pose, bearing=-0.1).wrong_transitions == 0
    assert _scored(grid3, "E/N", frame, pose, bearing=0.42).wrong_transitions == 1  # E/W, taken for E/N
    assert _scored(grid3, "E/W", frame, pose, bearing=-0.1).wrong_transitions == 1


def test_the_scorer_counts_a_transition_at_the_wrong_node(diem):
    # C's and D's DOWN signs both say STRAIGHTON; the robot is truly at D's, the navigator believed C's
    c, _ = _sign(diem, "C/DOWN")
    d, _ = _sign(diem, "D/DOWN")
    assert c.command == d.command
    x, y = diem.approach_point("D", Heading.NORTH)
    s = _scored(diem, "C/DOWN", "D/DOWN", (x, y, 0.0))
    assert s.wrong_transitions == 1 and s.wrong_decisions == 1 and s.put_downs[0].relocalise_s is None
    right = _scored(diem, "D/DOWN", "D/DOWN", (x, y, 0.0))
    assert right.wrong_transitions == 0 and right.put_downs[0].relocalise_s == 5.0


def test_the_scorer_counts_a_wrong_sign_at_the_right_node(grid3):
    """The right node read from another side: same command, other outcome (a heading the tables turn otherwise)."""
    by_node = {}
    for s in grid3.signs:
        by_node.setdefault((s.node, s.command), []).append(s)
    pair = next(v for v in by_node.values() if len(v) >= 2 and
                len({(grid3.next_state(s.node, grid3.heading_of_side(s.side), s.command) or ())
                     for s in v}) == len(v))
    believed, truly = pair[0], pair[1]
    pose = (*grid3.approach_point(truly.node, grid3.heading_of_side(truly.side)),
            grid3.heading_yaw(grid3.heading_of_side(truly.side)))
    s = _scored(grid3, believed.key, truly.key, pose)
    assert s.wrong_transitions == 1 and s.wrong_node_transitions == 0


def test_the_scorer_refuses_a_stop_in_the_wrong_place(diem):
    """A mission that stops away from where the signs lead is not a success, whatever the navigator believed."""
    scenario = load_scenario("demo-diem")
    plan = plan_trial(diem, scenario, 3, 0)
    plan.kidnaps[0].pose = (37.65, -10.6, 0.0)  # put down in H's hall: the signs lead to G from there
    res = run_trial(diem, dataclasses.replace(scenario, max_time_s=60.0), plan)
    assert not res.success  # 60 s are not enough to get from H's hall to G's STOP


def test_expected_calibration_error_of_hand_made_bins():
    from sim.scorer import expected_calibration_error

    perfect = np.zeros((10, 3))
    perfect[9] = (100, 97.0, 97)
    assert expected_calibration_error(perfect) == pytest.approx(0.0)
    over = np.zeros((10, 3))
    over[9] = (100, 99.0, 80)  # says 0.99, right 80%
    assert expected_calibration_error(over) == pytest.approx(0.19)


# -- simulator faults ------------------------------------------------------------------------------------------
def test_obstacles_always_leave_a_passage_and_put_downs_never_overlap_them(diem):
    cfg = WorldConfig(static_obstacles=8, moving_obstacles=2)
    for seed in range(6):
        world = SimWorld(diem, cfg, np.random.default_rng(seed), (*diem.approach_point("A", Heading.WEST), 0.0))
        discs = [(o.x, o.y, o.r) for o in world.obstacles]
        assert world._reachable.still_connected(discs)
        for o in world.obstacles:  # a put-down aimed right at an obstacle lands clear of it
            pose = world.put_down((o.x, o.y, 0.3))
            assert all(math.hypot(pose[0] - p.x, pose[1] - p.y) >= p.r + ROBOT_RADIUS_M for p in world.obstacles)
            assert diem.free.contains_point(pose[0], pose[1])


def test_an_obstacle_that_would_close_a_corridor_is_not_placed(grid3):
    world = SimWorld(grid3, WorldConfig(static_obstacles=0, moving_obstacles=0), np.random.default_rng(1),
                     (*grid3.approach_point("A", Heading.SOUTH), 0.0))
    # a disc in the middle of a 1.8 m corridor leaves 0.65 m each side: the robot (0.34 m) passes
    x, y = 5.0, 0.0
    assert grid3.free.contains_point(x, y)
    assert world._reachable.still_connected([(x, y, 0.25)])
    assert not world._reachable.still_connected([(x, y, 0.8)])  # 0.1 m each side: closed


def qrnav(*args):
    return subprocess.run([sys.executable, "-m", "qrnav_prob.cli", *args], capture_output=True, text=True,
                          timeout=900)


def test_experiment_smoke(tmp_path):
    out = tmp_path / "exp"
    r = qrnav("experiment", "kidnap", "--map", "grid3", "--trials", "2", "--seed", "4", "--workers", "2",
              "--out", str(out), "--json", "--max-time", "400")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    for key in ("kidnapped_success_rate", "kidnapped_success_ci95", "kidnapped_trials", "unkidnapped_trials",
                "baseline_kidnapped_success_rate", "wrong_per_1000_transitions", "median_first_sighting_s",
                "median_relocalise_s", "p95_relocalise_s", "camera_profile", "odometry_drift"):
        assert key in summary, key
    assert summary["camera_profile"] == "tb4-720p" and summary["odometry_drift"] == 0.05
    assert summary["kidnapped_trials"] + summary["unkidnapped_trials"] == 2
    rows = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert len(rows) == 4 and {r["navigator"] for r in rows} == {"ours", "baseline"}
    assert (out / "trials.csv").exists() and (out / "relocalise_cdf.png").stat().st_size > 5000
    # the summary is the rows': success over the kidnapped trials only, wrong transitions per 1000 executed
    for navigator, key in (("ours", "kidnapped_success_rate"), ("baseline", "baseline_kidnapped_success_rate")):
        kidnapped = [r for r in rows if r["navigator"] == navigator and r["kidnapped"]]
        expected = sum(r["success"] for r in kidnapped) / len(kidnapped) if kidnapped else None
        assert summary[key] == (None if expected is None else pytest.approx(expected)), (navigator, summary[key])
    ours = [r for r in rows if r["navigator"] == "ours"]
    transitions = sum(r["transitions"] for r in ours)
    wrong = sum(r["wrong_transitions"] for r in ours)
    assert summary["wrong_per_1000_transitions"] == pytest.approx(1000 * wrong / transitions if transitions else 0.0)
    assert summary["kidnapped_trials"] >= 1  # (seed 4: both trials are lifted during their missions)
    lo, hi = summary["kidnapped_success_ci95"]
    assert lo <= summary["kidnapped_success_rate"] <= hi


def test_a_trial_reruns_alone_with_its_seed(tmp_path):
    """--first-trial I --trials 1 is trial I of a longer run: the same plan, the same outcome."""
    runs = {}
    for name, extra in (("all", ["--trials", "2"]), ("alone", ["--trials", "1", "--first-trial", "1"])):
        r = qrnav("experiment", "kidnap", "--map", "grid3", "--seed", "4", "--workers", "1", "--no-baseline",
                  "--max-time", "300", "--out", str(tmp_path / name), *extra)
        assert r.returncode == 0, r.stderr
        runs[name] = [json.loads(line) for line in (tmp_path / name / "trials.jsonl").read_text().splitlines()]
    alone, = runs["alone"]
    again = next(row for row in runs["all"] if row["trial"] == 1)
    for key in TIMING_KEYS:
        alone.pop(key), again.pop(key)
    assert alone == again


def test_a_users_odometry_profile_file_reaches_the_world_and_the_filter(tmp_path):
    """--odometry-drift my.yaml (relative to where the command runs): every worker loads that file, for the world
    and for the estimators alike; its name alone (not a shipped one) would not be found there."""
    (tmp_path / "my-base.yaml").write_text("name: my-base\nsource: a user's own base\ndrift: 0.07\n"
                                           "filter_inflation: 1.2\n")
    r = subprocess.run([sys.executable, "-m", "qrnav_prob.cli", "experiment", "kidnap", "--map", "grid3", "--trials",
                        "1", "--seed", "4", "--workers", "1", "--no-baseline", "--max-time", "200", "--out", "o",
                        "--odometry-drift", "my-base.yaml", "--json"], capture_output=True, text=True, timeout=900,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1])["odometry_drift"] == 0.07
    row, = [json.loads(line) for line in (tmp_path / "o" / "trials.jsonl").read_text().splitlines()]
    assert row["odometry"] == row["filter_odometry"] == str((tmp_path / "my-base.yaml").resolve())
    assert row["outcome"] != "error", row


@pytest.mark.parametrize("args, what", [
    (["--map", "nowhere.yaml"], "no such file"), (["--trials", "0"], "--trials"),
    (["--estimator", "pf,kalman"], "--estimator"), (["--estimator", "pf,pf"], "--estimator"),
    (["--odometry-drift", "-1"], "--odometry-drift"), (["--odometry-drift", "nan"], "--odometry-drift"),
    (["--out", "/proc/forbidden"], "--out"), (["--exact-cell", "0"], "--exact-cell"),
    (["--first-trial", "-3"], "--first-trial"), (["--max-time", "0"], "--max-time"),
    (["--max-time", "nan"], "--max-time"), (["--seed", "-1"], "--seed"), (["--workers", "1000"], "--workers"),
    (["--trials", "1000000000"], "--trials"), (["--camera-profile", "tb5"], "camera profile"),
    (["--kidnaps", "0"], "--kidnaps"),
])
def test_experiment_bad_arguments_exit_2(tmp_path, args, what):
    base = ["experiment", "kidnap", "--trials", "1", "--out", str(tmp_path / "o")]
    r = qrnav(*base, *args)
    assert r.returncode == 2 and what in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_plans_depend_on_seed_and_index_only(diem):
    scenario = load_scenario("kidnap")
    a = plan_trial(diem, scenario, 9, 3)
    b = plan_trial(diem, scenario, 9, 3)
    c = plan_trial(diem, scenario, 9, 4)
    assert isinstance(a, TrialPlan) and vars(a) == vars(b) and vars(a) != vars(c)
    assert a.start[0] != diem.stop_node  # a route to drive, so that a lift can come during it


def test_success_needs_the_stop_read_right_at_its_node_and_no_wrong_transition(grid3):
    """The verdict on hand-made endings: each missing part fails the trial."""
    c = grid3.nodes["C"].centre
    at_c, away = np.array([c[0], c[1] + 0.3, 0.0]), np.array([c[0] - 5.0, c[1], 0.0])
    scorer = Scorer(grid3, 0.97)
    assert not scorer.success(True, at_c)  # no STOP executed
    scorer.stop = ("C", True)
    assert scorer.success(True, at_c)
    assert not scorer.success(False, at_c)  # the navigator did not stop on a STOP (it failed, or timed out)
    assert not scorer.success(True, away)  # stopped, but not at the STOP's node
    scorer.stop = ("C", False)
    assert not scorer.success(True, at_c)  # the STOP executed was not what the camera truly read
    scorer.stop, scorer.wrong_transitions = ("C", True), 1
    assert not scorer.success(True, at_c)  # a wrong turn on the way
