"""Negative information: what the camera did not read weighs the hypotheses that said it would."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qrnav_prob.errors import InputError
from qrnav_prob.estimation import EstimatorConfig, OdometryIncrement, Pose2D, Sighting, make_estimator
from qrnav_prob.estimation.dead_reckoning import DeadReckoning
from qrnav_prob.estimation.unseen import UnseenConfig, UnseenModel
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.robot.config import unseen_config_for

# the corridor fixture (conftest.py): A - B - C along +x; GOBACK at A and at B, STOP at C. Read GOBACK at 2 m: the
# robot is in front of A's sign or of B's. Turn round and drive 4 m: from B, C's STOP sign is then 2.8 m ahead,
# head-on; from A, B has no sign on that side. The hypotheses differ only in that sign.

READ_AT_M = 2.0
DRIVE_M = 4.0


def _goback(stamp=0.0) -> Sighting:
    return Sighting(payload="GOBACK", range_m=READ_AT_M, bearing_rad=0.0, range_sigma_m=0.03, bearing_sigma_rad=0.01,
                    sign_yaw_rad=0.0, sign_yaw_sigma_rad=0.03, yaw_ambiguous=False, stamp=stamp)


def _turn_round_and_drive(est, frames_per_step: int, read_on_the_way: tuple[str, ...] = ()) -> None:
    """Turn 180 degrees (0.1 rad steps) and drive DRIVE_M ahead (0.1 m steps), with frames of nothing read
    (``read_on_the_way`` while driving)."""
    odo, t = Pose2D(0.0, 0.0, 0.0), 0.0
    steps = [(math.pi / 10, 0.0)] * 10 + [(0.0, 0.1)] * int(round(DRIVE_M / 0.1))
    for dyaw, dx in steps:
        new = Pose2D(odo.x + dx * math.cos(odo.yaw + dyaw), odo.y + dx * math.sin(odo.yaw + dyaw), odo.yaw + dyaw)
        est.predict(OdometryIncrement(odo, new, t, t + 0.5))
        odo, t = new, t + 0.5
        for _ in range(frames_per_step):
            est.camera_frame(list(read_on_the_way) if dx else [], 0.0)


def _mass_near(est, x: float, radius: float = 1.5) -> float:
    poses, w = est.weighted_poses()
    return float(w[np.abs(poses[:, 0] - x) < radius].sum())


@pytest.mark.parametrize("kind", ["pf", "fg", "exact"])
def test_a_sign_one_hypothesis_should_see_and_the_camera_did_not_read_weighs_it_down(corridor, kind):
    """Every estimator: with the frames' silence the B hypothesis (which should read STOP) loses to A."""
    end_a, end_b = 0.6 + READ_AT_M + DRIVE_M, 10.6 + READ_AT_M + DRIVE_M
    ratios = {}
    for frames in (0, 4):
        est = make_estimator(kind, corridor, np.random.default_rng(5))
        est.update(_goback())
        _turn_round_and_drive(est, frames)
        ratios[frames] = _mass_near(est, end_b) / max(_mass_near(est, end_a), 1e-12)
        assert est.stats["unseen"] == (0 if frames == 0 else est.stats["unseen"])
    assert 0.5 < ratios[0] < 2.0, ratios  # without negative information the twins stay even
    assert ratios[4] < 0.2 * ratios[0], ratios  # detect_probability 0.8: at least one window's factor


def test_the_windows_model_is_what_the_map_says(corridor):
    """The scenario's premise, from the map's geometry: STOP in the confident view from B's end pose only."""
    model = UnseenModel(corridor, math.radians(31.5), UnseenConfig())
    window = model.window({0, 1}, 4.0)  # GOBACK was read: only STOP is tested
    poses = np.array([[0.6 + READ_AT_M + DRIVE_M, -0.6, 0.0], [10.6 + READ_AT_M + DRIVE_M, -0.6, 0.0]])
    assert model.counts(poses, window).tolist() == [0, 1]
    assert model.log_factor(poses, window)[1] == pytest.approx(math.log(1 - UnseenConfig().detect_probability))


def test_reach_shrinks_with_turn_rate_and_ends_at_the_near_limit(corridor):
    cfg = UnseenConfig(range_m=4.0, min_range_m=0.9, blur_reach_m_rad_s=0.6)
    model = UnseenModel(corridor, math.radians(31.5), cfg)
    assert model.reach(0.0) == 4.0
    assert model.reach(0.3) == pytest.approx(2.0)
    assert model.reach(-0.3) == pytest.approx(2.0)
    assert model.reach(1.0) == 0.0  # 0.6 m: nearer than the near limit, the frame does not count


def test_nothing_nearer_than_the_near_limit_or_past_the_reach_is_tested(corridor):
    model = UnseenModel(corridor, math.radians(31.5), UnseenConfig(range_m=4.0, min_range_m=0.9))
    stop = corridor.signs[2]
    window = model.window({0, 1}, 2.0)
    poses = np.array([[stop.x - d, stop.y, 0.0] for d in (0.5, 1.5, 2.5)])
    assert model.counts(poses, window).tolist() == [0, 1, 0]


def test_a_payload_read_recently_exempts_its_signs(corridor):
    est = make_estimator("pf", corridor, np.random.default_rng(1))
    assert est.unseen.window(set(range(3)), 4.0) is None  # every sign exempt: nothing to test
    est.camera_frame(["STOP"], 0.0)
    window = None
    for _ in range(5):
        est.camera_frame([], 0.0)
    stop_exempt = {k for k, s in enumerate(corridor.signs) if s.payload == "STOP"}
    window = est.unseen.window(set().union(*est.views._recent), 4.0)
    assert not window.tested[list(stop_exempt)].any() and window.tested.sum() == 2


def test_windows_need_motion_frames_at_one_view_and_a_slow_enough_turn(corridor):
    est = make_estimator("pf", corridor, np.random.default_rng(2))
    est.set_pose(Pose2D(16.6, -0.6, 0.0), np.diag([0.01, 0.01, 0.001]))
    assert not est.camera_frame([], 0.0) and not est.camera_frame([], 0.0)
    assert est.camera_frame([], 0.0)  # the third frame at this view: the first window since the prior
    for _ in range(20):  # standing still: the same view says nothing new
        assert not est.camera_frame([], 0.0)
    odo = Pose2D(0.0, 0.0, 0.0)
    moved = Pose2D(0.35, 0.0, 0.0)
    est.predict(OdometryIncrement(odo, moved, 0.0, 1.0))
    assert not est.camera_frame([], 3.0)  # turning fast: blurred, does not count
    assert [est.camera_frame([], 0.0) for _ in range(3)] == [False, False, True]
    assert est.stats["unseen"] == 2


def test_bad_turn_rates_are_refused_and_lifted_frames_ignored(corridor):
    est = make_estimator("pf", corridor, np.random.default_rng(3))
    for bad in (float("nan"), float("inf"), "0.1", None):
        with pytest.raises(InputError, match="turn rate"):
            est.camera_frame([], bad)
    before = est.weights.copy()
    est.kidnapped()
    assert not any(est.camera_frame([], 0.0) for _ in range(10))
    assert np.array_equal(est.weights, before)


def test_garbage_payloads_exempt_nothing_and_move_nothing(corridor):
    est = make_estimator("pf", corridor, np.random.default_rng(4))
    est.camera_frame(["", "not a sign", "\u0085LEFT", "GOBACK\x00"], 0.0)
    assert est.views._recent[-1] == set()


def test_silence_before_the_first_sighting_weighs_its_proposals(corridor):
    """Global phase: silence where the B hypothesis should have read STOP counts against B at the first sighting.

    The robot starts facing +x where, under B, C's STOP sign is 2.8 m ahead; it reads nothing, turns round and
    drives 4 m reading GOBACK ahead, fused at 2 m: the first sighting's proposals are driven back through the
    windows.
    """
    ratios = {}
    for frames in (0, 3):
        est = make_estimator("pf", corridor, np.random.default_rng(6))
        for _ in range(frames):
            est.camera_frame([], 0.0)
        _turn_round_and_drive(est, frames, ("GOBACK",))
        assert est.is_global
        est.update(_goback())
        ratios[frames] = _mass_near(est, 10.6 + READ_AT_M) / max(_mass_near(est, 0.6 + READ_AT_M), 1e-12)
    assert 0.5 < ratios[0] < 2.0, ratios
    assert ratios[3] < 0.5 * ratios[0], ratios  # (diluted: the proposals spread by the 12 deg sign-yaw floor)


def test_dead_reckoning_ignores_silence(corridor):
    est = DeadReckoning(corridor, np.random.default_rng(0), start=Pose2D(16.6, -0.6, 0.0))
    for _ in range(5):
        est.camera_frame([], 0.0)
    assert est.belief().mean[0] == pytest.approx(16.6)


def test_disabled_negative_information_applies_no_window(corridor):
    cfg = EstimatorConfig(unseen=UnseenConfig(enabled=False))
    est = make_estimator("pf", corridor, np.random.default_rng(0), cfg)
    est.set_pose(Pose2D(16.6, -0.6, 0.0), np.diag([0.01, 0.01, 0.001]))
    assert not any(est.camera_frame([], 0.0) for _ in range(10))


@pytest.mark.parametrize("profile", ["tb4-720p", "tb4-preview", "vga"])
def test_confident_view_comes_from_the_profiles_measured_reader(profile):
    """Each profile's view: inside the sighting gates' reach, the near end past where codes overflow the frame."""
    from qrnav_prob.robot.config import sighting_config_for

    cam = load_camera_profile(profile)
    unseen, sighting = unseen_config_for(cam, 0.2), sighting_config_for(cam, 0.2)
    assert unseen.enabled
    assert 0.5 < unseen.min_range_m < unseen.range_m < sighting.max_range_m
    assert 0.05 < unseen.blur_reach_m_rad_s < unseen.range_m
    wide = {"tb4-720p": 3.0, "vga": 1.2, "tb4-preview": 0.9}[profile]
    assert unseen.range_m >= wide


def test_a_view_seen_once_is_not_counted_again(corridor):
    """Turning away and back to the same view: the same evidence, applied once."""
    est = make_estimator("pf", corridor, np.random.default_rng(8))
    est.set_pose(Pose2D(16.6, -0.6, 0.0), np.diag([0.01, 0.01, 0.001]))
    frames = lambda: [est.camera_frame([], 0.0) for _ in range(3)]  # noqa: E731
    assert frames()[-1]  # the first window here
    odo, t = Pose2D(0.0, 0.0, 0.0), 0.0
    for turn in (0.5, -0.5):  # away, and back to the first view
        new = Pose2D(0.0, 0.0, odo.yaw + turn)
        est.predict(OdometryIncrement(odo, new, t, t + 1.0))
        odo, t = new, t + 1.0
        frames()
    assert est.stats["unseen"] == 2  # the view turned to counted; the one returned to did not
    seen = est.seen_views()
    assert seen.shape == (2, 3) and np.allclose(seen[0], 0.0, atol=1e-9)  # the first view is where it stands now
    est.kidnapped()
    est.released()
    assert est.seen_views().shape == (0, 3)  # a put-down forgets the views


def test_the_policy_is_told_whether_the_view_here_was_read(corridor):
    """looked_here: False after a new prior and after a move (the view has not been read yet), True once min_frames
    frames were read where the robot stands (the policy then does not wait to look there again)."""
    est = make_estimator("pf", corridor, np.random.default_rng(2))
    est.set_pose(Pose2D(16.6, -0.6, 0.0), np.diag([0.01, 0.01, 0.001]))
    assert not est.looked_here
    for _ in range(est.views.cfg.min_frames):
        est.camera_frame([], 0.0)
    assert est.looked_here
    est.predict(OdometryIncrement(Pose2D(0.0, 0.0, 0.0), Pose2D(0.6, 0.0, 0.0), 0.0, 1.0))
    est._flush_motion()
    assert not est.looked_here
