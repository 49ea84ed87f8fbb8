"""The odometry motion model: its samples spread as its configuration says (Probabilistic Robotics, Table 5.6)."""

import dataclasses
import math

import numpy as np
import pytest

from qrnav_prob.estimation.motion import MotionModelConfig, sample_motion


@pytest.mark.parametrize("rot1, trans, rot2", [(0.0, 0.5, 0.0), (0.3, 0.2, -0.1), (0.0, 0.0, 0.8)])
def test_sampled_odometry_spreads_as_configured(rot1, trans, rot2):
    cfg = MotionModelConfig(alpha1=0.02, alpha2=0.004, alpha3=0.01, alpha4=0.001)
    n = 200_000
    out = sample_motion(np.zeros((n, 3)), rot1, trans, rot2, cfg, np.random.default_rng(1))
    # written out from the alphas, not from cfg.variances
    var_rot1 = cfg.alpha1 * rot1**2 + cfg.alpha2 * trans**2
    var_trans = cfg.alpha3 * trans**2 + cfg.alpha4 * (rot1**2 + rot2**2)
    var_rot2 = cfg.alpha1 * rot2**2 + cfg.alpha2 * trans**2
    along = out[:, 0] * math.cos(rot1) + out[:, 1] * math.sin(rot1)  # distance along the first turn's heading
    if trans > 0:
        assert np.std(along) == pytest.approx(math.sqrt(var_trans), rel=0.03)
        assert np.mean(along) == pytest.approx(trans, abs=3 * math.sqrt(var_trans / n) + 1e-3)
    heading = np.angle(np.exp(1j * (out[:, 2] - rot1 - rot2)))
    assert np.std(heading) == pytest.approx(math.sqrt(var_rot1 + var_rot2), rel=0.03)


def test_a_put_down_pose_whose_drive_since_runs_through_a_wall_is_not_where_the_robot_was(grid3):
    """survives_history drives each proposed pose back along the odometry since the put-down: a pose from which
    that drive leaves free space gets factor 0, one from which it stays free keeps 1 (noise-free model here)."""
    from qrnav_prob.estimation.motion import survives_history

    still = MotionModelConfig(alpha1=0.0, alpha2=0.0, alpha3=0.0, alpha4=0.0)
    history = [(0.0, 0.5, 0.0)] * 4  # 2 m straight ahead since the put-down
    poses = np.array([[10.0, 5.0, math.pi / 2],  # in the middle column, 2 m north of a free point
                      [12.5, 10.0, math.pi / 2],  # in the middle row: 2 m back south is inside the block
                      [15.0, 10.0, 0.0]])  # in the middle row heading east: 2 m back west is still the row
    factor = survives_history(poses, history, still, grid3.free, np.random.default_rng(0))
    assert factor.tolist() == [1.0, 0.0, 1.0]


def test_a_history_is_driven_back_with_the_wheels_systematic_error_so_the_true_pose_survives_it(grid3):
    """Real odometry errs systematically (a turn scale for the whole run): GRID3's middle row driven west for
    9.5 m, a right turn the odometry reports 10% short, 5 m north. Driven back with the reported turn, the
    true pose's path ends 1.35 m off the row's centre, in its wall; with the prior's turn-scale error drawn per
    pose, the draws whose turn comes near enough survive (about half at sigma 0.05), as they must for the
    put-down prior to keep the truth."""
    from qrnav_prob.estimation.motion import survives_history

    history = [(0.0, 0.5, 0.0)] * 19 + [(-math.pi / 2 / 1.1, 0.0, 0.0)] + [(0.0, 0.5, 0.0)] * 10
    truth = np.tile([10.0, 15.0, math.pi / 2], (2000, 1))
    still = MotionModelConfig(alpha1=0.0, alpha2=0.0, alpha3=0.0, alpha4=0.0)
    biased = dataclasses.replace(still, turn_scale_sigma=0.05)
    assert survives_history(truth, history, still, grid3.free, np.random.default_rng(0)).mean() == 0.0
    share = survives_history(truth, history, biased, grid3.free, np.random.default_rng(0)).mean()
    assert 0.2 < share < 0.8


def test_the_compiled_drive_back_is_the_numpy_drive_it_replaced(grid3):
    """``kernels.drive_back`` (one pass per run of increments) gives the factors of the numpy loop it replaced
    (one (N, 3) draw and six column operations per chunk, then a raster look-up), on the same random stream: a
    noisy model, per-pose scales, a history that turns through GRID3's rows and columns."""
    from qrnav_prob.estimation.motion import chunked, draw_scales, survives_history

    cfg = dataclasses.replace(MotionModelConfig(alpha1=0.05, alpha2=0.01, alpha3=0.02, alpha4=0.005),
                              scale_sigma=0.03, turn_scale_sigma=0.05)
    history = [(0.0, 0.1, 0.0)] * 10 + [(0.2, 0.0, 0.0)] * 8 + [(0.0, 0.1, 0.02)] * 10
    rng = np.random.default_rng(8)
    poses = np.column_stack([grid3.free.sample(3000, rng), rng.uniform(-math.pi, math.pi, 3000)])
    got = survives_history(poses, history, cfg, grid3.free, np.random.default_rng(9))

    rng = np.random.default_rng(9)  # the numpy loop, written out
    weight, p = np.ones(len(poses)), poses.copy()
    scales = draw_scales(cfg, len(poses), rng)
    move, turn = 1.0 + scales[:, 0], 1.0 + scales[:, 1]
    for rot1, trans, rot2 in reversed(chunked(history)):
        noise = rng.standard_normal((len(p), 3))
        sd = [math.sqrt(v) for v in cfg.variances(rot1, trans, rot2)]
        heading = p[:, 2] - (rot2 * turn + sd[2] * noise[:, 2])
        p[:, 0] -= (trans * move + sd[1] * noise[:, 1]) * np.cos(heading)
        p[:, 1] -= (trans * move + sd[1] * noise[:, 1]) * np.sin(heading)
        p[:, 2] = heading - (rot1 * turn + sd[0] * noise[:, 0])
        weight *= grid3.free.contains(p[:, 0], p[:, 1])
    assert 0.05 < weight.mean() < 0.95 and np.array_equal(got, weight)
