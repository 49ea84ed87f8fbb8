"""The active evidence policy: it picks what splits the hypotheses, per second, from what the map predicts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qrnav_prob.estimation.unseen import UnseenConfig, UnseenModel
from qrnav_prob.mapfile import parse_map
from qrnav_prob.navigation.actions import DriveForward, Rotate, Wait
from qrnav_prob.navigation.decisions import NavigatorConfig, NavState
from qrnav_prob.navigation.evidence import EvidencePolicy, EvidencePolicyConfig, entropy_bits
from qrnav_prob.navigation.executor import Executor, ExecutorConfig
from qrnav_prob.navigation.navigator import Navigator
from qrnav_prob.records import Scan, Sighting, SignAssociation

FALLBACK = [DriveForward(10.0)]


def policy_for(model, **cfg):
    view = UnseenModel(model, math.radians(31.5), UnseenConfig())
    return EvidencePolicy(model, view, 0.8, EvidencePolicyConfig(**cfg))


def twin_cloud(centres, n=200, seed=0):
    """Equal clouds (5 cm, 1 deg) around each (x, y, yaw)."""
    rng = np.random.default_rng(seed)
    shape = rng.normal(0.0, [0.05, 0.05, 0.02], (n, 3))
    poses = np.concatenate([np.asarray(c) + shape for c in centres])
    return poses, np.full(len(poses), 1.0 / len(poses))


def test_twins_that_one_drive_tells_apart_get_that_drive(corridor):
    """In front of A's or B's GOBACK sign, facing -x: turning round and driving shows C's STOP sign from B only."""
    policy = policy_for(corridor)
    poses, w = twin_cloud([(2.6, -0.6, math.pi), (12.6, -0.6, math.pi)])
    choice = policy.choose(poses, w, None, np.random.default_rng(1), FALLBACK)
    assert choice.entropy_bits == pytest.approx(1.0, abs=0.05)
    assert choice.candidate is not None and choice.candidate.drive_m >= 3.0
    assert abs(abs(choice.candidate.turn) - math.pi) < 0.3  # turned round: towards C
    assert choice.gain_bits > 0.5  # the STOP sign is read with p 0.8: 0.8 of the bit
    assert isinstance(choice.plan[0], Rotate) and isinstance(choice.plan[-1], DriveForward | Rotate)


def test_the_choice_is_information_per_second_not_information(corridor):
    """An approach that gains a hair more (0.615 vs 0.61 bits) but takes 35 s instead of 14 loses to the drive:
    the policy maximises expected bits per second."""
    policy = policy_for(corridor)
    poses, w = twin_cloud([(2.6, -0.6, math.pi), (12.6, -0.6, math.pi)])
    choice = policy.choose(poses, w, None, np.random.default_rng(1), FALLBACK)
    assert choice.candidate.label.startswith("drive") and choice.seconds < 20.0, choice.candidate.label
    rate = choice.gain_bits / choice.seconds
    hyp = policy._draw(poses, w, np.random.default_rng(1))
    states = corridor.state_index(hyp[:, 0], hyp[:, 1], hyp[:, 2])
    candidates, signatures, seconds = policy._evaluate(hyp, None)
    entropy = choice.entropy_bits
    gains = np.array([entropy - policy._posterior_entropy(sig, states) for sig in signatures])
    assert gains.max() > choice.gain_bits  # a candidate gains more ...
    assert (gains / seconds).max() == pytest.approx(rate, rel=1e-9)  # ... but none gains faster


def test_a_sure_belief_has_nothing_to_gain_and_falls_back(corridor):
    policy = policy_for(corridor)
    poses, w = twin_cloud([(2.6, -0.6, math.pi)])
    choice = policy.choose(poses, w, None, np.random.default_rng(1), FALLBACK)
    assert choice.entropy_bits == pytest.approx(0.0, abs=1e-9)
    assert choice.candidate is None and choice.plan == FALLBACK


def test_the_lidar_bounds_the_drives(corridor):
    """A wall 1.2 m ahead in the real scan: no candidate drives further that way."""
    policy = policy_for(corridor)
    poses, w = twin_cloud([(2.6, -0.6, 0.0), (12.6, -0.6, 0.0)])
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    ranges = np.where(np.abs(angles) < 0.3, 1.2, 8.0)
    scan = Scan(float(angles[0]), float(angles[1] - angles[0]), ranges, 12.0)
    candidates, _, _ = policy._evaluate(policy._draw(poses, w, np.random.default_rng(0)), scan)
    ahead = [c for c in candidates if c.drive_m > 0 and abs(c.turn) < 0.3]
    assert ahead == []


def test_no_candidate_drive_is_one_the_executor_would_stop_at_once(corridor):
    """An obstacle just inside the executor's lane, beside the line ahead: the executor stops a drive there
    within a few centimetres, so the policy must not offer it (it would be chosen again and again, found in a
    DIEM trial that spent its 600 s budget so)."""
    policy = policy_for(corridor)
    executor = Executor(ExecutorConfig())
    poses, w = twin_cloud([(2.6, -0.6, 0.0), (12.6, -0.6, 0.0)])
    angles = np.linspace(-math.pi, math.pi, 1440, endpoint=False)
    lateral = executor.lane_half_width_m - 0.01
    ranges = np.full(len(angles), 8.0)
    for ahead_m in np.arange(0.3, 3.0, 0.02):  # a post beside the lane's edge, every 2 cm ahead
        k = np.argmin(np.abs(angles - math.atan2(lateral, ahead_m)))
        ranges[k] = min(ranges[k], math.hypot(ahead_m, lateral))
    scan = Scan(float(angles[0]), float(angles[1] - angles[0]), ranges, 12.0)
    free_m = float(scan.free_along(0.0, executor.lane_half_width_m)[0])
    assert free_m < executor.cfg.stop_clearance_m  # the executor would end a drive ahead at once
    hyp = policy._draw(poses, w, np.random.default_rng(0))
    candidates, _, _ = policy._evaluate(hyp, scan)
    assert [c for c in candidates if c.drive_m > 0 and abs(c.turn) < 1e-6] == []
    # with drives around allowed, one may be offered (the local planner steers past); a plain one never
    candidates, _, _ = policy._evaluate(hyp, scan, around=True)
    assert all(c.around for c in candidates if c.drive_m > 0 and abs(c.turn) < 1e-6)


LIDAR = np.linspace(-math.pi, math.pi, 720, endpoint=False)


def lidar_in(model, pose, post=None, wall_across_m=None):
    """A lidar scan from ``pose`` of the map's walls, and of a round post (x, y, r) or a wall across the
    corridor this far ahead that the map does not have."""
    ranges = model.free.clearances(pose[0], pose[1], pose[2] + LIDAR, 12.0)
    if post is not None:
        dx, dy, r = post[0] - pose[0], post[1] - pose[1], post[2]
        c, s = np.cos(LIDAR + pose[2]), np.sin(LIDAR + pose[2])
        along, miss = dx * c + dy * s, (dx * s - dy * c) ** 2
        hit = (along > 0) & (miss <= r**2)
        ranges = np.where(hit, np.minimum(ranges, along - np.sqrt(np.maximum(r**2 - miss, 0.0))), ranges)
    if wall_across_m is not None:
        ahead = np.cos(LIDAR) > 0.05
        ranges = np.where(ahead, np.minimum(ranges, wall_across_m / np.maximum(np.cos(LIDAR), 0.05)), ranges)
    return Scan(float(LIDAR[0]), float(LIDAR[1] - LIDAR[0]), np.where(ranges >= 12.0, np.inf, ranges), 12.0)


def test_a_drive_may_pass_an_obstacle_the_map_has_not_but_never_a_wall(corridor):
    """Twins facing along the corridor with a post 1.5 m ahead: the drives beyond it are offered as drives
    around (the lidar sees past it, and the map explains the rest of the scan); with a wall across the
    corridor, or a scan the map does not explain (the hypotheses are wrong), nothing is offered beyond the
    block, and after a failed drive around (around=False) neither."""
    policy = policy_for(corridor)
    poses, w = twin_cloud([(2.6, -0.6, 0.0), (12.6, -0.6, 0.0)])
    hyp = policy._draw(poses, w, np.random.default_rng(0))
    truth = (2.6, -0.6, 0.0)
    post = lidar_in(corridor, truth, post=(4.1, -0.55, 0.25))
    candidates, _, _ = policy._evaluate(hyp, post, around=True)
    far = [c for c in candidates if abs(c.turn) < 1e-6 and c.drive_m > 1.5]
    assert far and all(c.around for c in far) and {c.drive_m for c in far} >= {3.0, 5.0}
    assert policy._plan(far[0])[-1] == DriveForward(far[0].drive_m, explore=False, around=True)
    for scan in (lidar_in(corridor, truth, wall_across_m=1.5),  # a wall across the lane
                 lidar_in(corridor, (2.6, 0.5, 0.3), post=(4.1, 0.9, 0.25))):  # not where the hypotheses are
        candidates, _, _ = policy._evaluate(hyp, scan, around=True)
        assert not [c for c in candidates if c.around]
    candidates, _, _ = policy._evaluate(hyp, post, around=False)
    assert not [c for c in candidates if c.around]


def test_a_global_belief_is_sampled_from_free_space_and_the_choice_is_reproducible(diem):
    policy = policy_for(diem)
    empty = (np.zeros((0, 3)), np.zeros(0))
    a = policy.choose(*empty, None, np.random.default_rng(3), FALLBACK)
    b = policy.choose(*empty, None, np.random.default_rng(3), FALLBACK)
    assert a.candidate == b.candidate and a.gain_bits == b.gain_bits
    assert a.entropy_bits > 3.0  # spread over the map's states
    assert a.cpu_ms > 0.0


def test_looks_are_plans_of_a_turn_and_a_pause_and_a_look_here_a_wait(corridor):
    policy = policy_for(corridor, pause_s=1.5)
    from qrnav_prob.navigation.evidence import Candidate

    assert policy._plan(Candidate(0.0, 0.0)) == [Wait(1.5)]
    assert policy._plan(Candidate(1.0, 0.0)) == [Rotate(1.0, 1.5, 1.5)]
    assert policy._plan(Candidate(1.0, 2.0, -0.5)) == [Rotate(1.0, 0.0, 1.5), DriveForward(2.0, explore=False),
                                                         Rotate(-0.5, 1.5, 1.5)]


def _belief(model, x, y, yaw, p):
    from qrnav_prob.records import Belief

    s = int(model.state_index(np.array([x]), np.array([y]), np.array([yaw]))[0])
    node, heading = model.state_name(s)
    dist = np.full(model.n_states, (1 - p) / (model.n_states - 1))
    dist[s] = p
    return Belief(node, heading.name, p, dist, list(model.state_names), np.array([x, y, yaw]), np.eye(3), 10.0,
                  False, False)


def test_the_navigator_asks_the_policy_while_unsure_and_gives_up_on_its_time_budget(corridor):
    nav = Navigator(corridor, NavigatorConfig(localise_budget_s=30.0))
    poses, w = twin_cloud([(2.6, -0.6, math.pi), (12.6, -0.6, math.pi)])
    nav.use_evidence(policy_for(corridor), lambda: (poses, w, None, False, None))
    b = _belief(corridor, 2.6, -0.6, math.pi, 0.5)
    assert nav.start(0.0, b) == [Wait(nav.config.sign_wait_s)]  # first the view in front (not read yet)
    plan = nav.on_done(1.5, b)
    assert nav.state == NavState.LOCALISING and len(nav.policy_choices) == 1
    assert plan == nav.policy_choices[0][1].plan
    for t in (10.0, 20.0, 29.0):  # done, still unsure: the policy again
        nav.on_done(t, b)
    assert len(nav.policy_choices) == 4 and nav.state == NavState.LOCALISING
    nav.on_done(31.0, b)
    assert nav.state == NavState.FAILED and nav.stop_reason == "could not localise"


def test_after_a_put_down_the_view_in_front_is_read_before_the_policy_turns_away(corridor):
    """The put-down is reported at once, the first frame later: a turn decided before it loses that view."""
    looked = [False]
    poses, w = twin_cloud([(2.6, -0.6, math.pi), (12.6, -0.6, math.pi)])
    nav = Navigator(corridor, NavigatorConfig())
    nav.use_evidence(policy_for(corridor), lambda: (poses, w, None, looked[0], None))
    b = _belief(corridor, 2.6, -0.6, math.pi, 0.5)
    nav.on_kidnapped(0.0)
    assert nav.on_released(5.0, b) == [Wait(nav.config.sign_wait_s)] and nav.policy_choices == []
    assert nav.on_done(6.5, b) == nav.policy_choices[0][1].plan  # then the policy, once
    nav.on_kidnapped(10.0)
    looked[0] = True  # the camera has read the view already: no wait
    assert nav.on_released(12.0, b) == nav.policy_choices[1][1].plan


def test_the_passive_policy_is_the_original_exploration(corridor):
    nav = Navigator(corridor, NavigatorConfig(policy="passive"))
    nav.use_evidence(policy_for(corridor), lambda: (np.zeros((0, 3)), np.zeros(0), None, False, None))
    b = _belief(corridor, 2.6, -0.6, math.pi, 0.5)
    from qrnav_prob.navigation.discovery import discovery_sequence

    assert nav.start(0.0, b) == discovery_sequence() and nav.policy_choices == []


def test_views_already_seen_are_worth_nothing(corridor):
    """The twins of the first test: with every view on the way there already seen, no drive gains anything."""
    policy = policy_for(corridor, approach_reach_m=0.0)
    poses, w = twin_cloud([(2.6, -0.6, math.pi), (12.6, -0.6, math.pi)])
    along = np.arange(0.0, 9.0, 0.25)
    seen = np.array([(-s, 0.0, math.pi) for s in along] + [(-s, 0.0, -math.pi) for s in along])
    fresh = policy.choose(poses, w, None, np.random.default_rng(1), FALLBACK)
    stale = policy.choose(poses, w, None, np.random.default_rng(1), FALLBACK, seen=seen)
    assert fresh.candidate.drive_m > 0 and abs(abs(fresh.candidate.turn) - math.pi) < 0.3
    assert stale.gain_bits < 0.1 * fresh.gain_bits


def test_a_sighting_that_settles_enough_of_the_belief_mid_action_makes_the_policy_choose_again(corridor):
    """The running action was chosen for hypotheses the sighting has removed: with replan_bits, choose anew."""
    poses, w = twin_cloud([(2.6, -0.6, math.pi), (12.6, -0.6, math.pi)])
    sign = corridor.signs[0]
    z = Sighting(sign.payload, 2.0, 0.1, 0.02, 0.005)
    unsure = SignAssociation({0: 0.6}, {0: 0.6})  # not a sure reading: the sighting only moves the belief
    vague, sharper = _belief(corridor, 2.6, -0.6, math.pi, 0.5), _belief(corridor, 2.6, -0.6, math.pi, 0.9)
    assert entropy_bits(vague.distribution) - entropy_bits(sharper.distribution) > 1.0
    for replan_bits, sharper_replans in ((1.0, True), (0.0, False)):
        nav = Navigator(corridor, NavigatorConfig(evidence=EvidencePolicyConfig(replan_bits=replan_bits)))
        nav.use_evidence(policy_for(corridor), lambda: (poses, w, None, True, None))
        nav.start(0.0, vague)
        assert len(nav.policy_choices) == 1 and nav.state == NavState.LOCALISING
        assert nav.on_sighting(2.0, z, vague, unsure) is None  # nothing settled: the action goes on
        plan = nav.on_sighting(3.0, z, sharper, unsure)
        assert (plan is not None) == sharper_replans
        assert len(nav.policy_choices) == 1 + sharper_replans
        if sharper_replans:
            assert plan == nav.policy_choices[-1][1].plan
            assert nav.on_sighting(3.5, z, sharper, unsure) is None  # measured from the new choice


def test_after_a_drive_around_failed_the_next_choice_keeps_clear_of_blocks(corridor):
    """Twins facing C, a post 1.5 m ahead: the drive that tells them apart goes around it; when that drive
    fails (the executor found no way past), the navigator's next choice is no drive around, then they are
    allowed again."""
    nav = Navigator(corridor, NavigatorConfig(localise_budget_s=300.0))
    poses, w = twin_cloud([(2.6, -0.6, 0.0), (12.6, -0.6, 0.0)])
    scan = lidar_in(corridor, (2.6, -0.6, 0.0), post=(4.1, -0.55, 0.25))
    nav.use_evidence(policy_for(corridor), lambda: (poses, w, scan, True, None))
    b = _belief(corridor, 2.6, -0.6, 0.0, 0.5)
    nav.start(0.0, b)
    first = nav.policy_choices[-1][1]
    assert first.candidate is not None and first.candidate.around, first.candidate
    nav.on_goal_failed(30.0, b)
    after = nav.policy_choices[-1][1]
    assert len(nav.policy_choices) == 2 and (after.candidate is None or not after.candidate.around)
    nav.on_done(40.0, b)
    assert nav.policy_choices[-1][1].candidate.around


def test_a_drive_may_end_in_a_look_to_the_side_when_that_splits_the_twins_sooner(corridor_data):
    """Twins facing +x at 2 m and 12 m; a sign on the wall at 14.5 m faces across the corridor. Driving 3 m and
    looking left reads it from the second twin only (14 s); without end looks the best is a 5 m drive to C's
    STOP sign (18.7 s). Ends in a look are the default."""
    corridor_data["signs"].append({"node": "B", "side": "S", "payload": "GOBACK", "pose": [14.5, 1.2, -90.0],
                                   "size_m": 0.2})
    model = parse_map(corridor_data, "corridor with a side sign (test map)")
    poses, w = twin_cloud([(2.0, 0.0, 0.0), (12.0, 0.0, 0.0)])
    ahead = policy_for(model, end_looks_deg=0.0).choose(poses, w, None, np.random.default_rng(1), FALLBACK)
    assert ahead.candidate.drive_m == 5.0 and ahead.candidate.final_turn == 0.0, ahead.candidate.label
    looking = policy_for(model).choose(poses, w, None, np.random.default_rng(1), FALLBACK)
    c = looking.candidate
    assert (c.turn, c.drive_m, c.final_turn) == (0.0, 3.0, pytest.approx(math.pi / 2)), c.label
    assert looking.gain_bits > 0.5 and looking.gain_bits / looking.seconds > ahead.gain_bits / ahead.seconds
    assert [type(a) for a in looking.plan] == [DriveForward, Rotate] and looking.plan[1].pause_s > 0.0


@pytest.mark.parametrize("yaw", [0.5, -0.6])
def test_put_down_askew_the_policy_drives_along_the_corridor_not_into_its_wall(corridor, yaw):
    """Twins at 2 m and 12 m facing 29 or 34 deg off the corridor: the plain drives end at the wall within 2 m,
    and the best left is the 25 s approach; a drive turned onto the map's heading reads C's STOP sign from the
    second twin in 19 s."""
    poses, w = twin_cloud([(2.0, 0.0, yaw), (12.0, 0.0, yaw)])
    plain = policy_for(corridor, aligned_drives=False).choose(poses, w, None, np.random.default_rng(1), FALLBACK)
    assert plain.candidate.label.startswith("approach"), plain.candidate.label
    aligned = policy_for(corridor, aligned_drives=True).choose(poses, w, None, np.random.default_rng(1), FALLBACK)
    c = aligned.candidate
    assert c.drive_m == 5.0 and c.turn == pytest.approx(-yaw, abs=0.05), c.label
    assert aligned.gain_bits > 0.5 and aligned.seconds < plain.seconds - 5.0
