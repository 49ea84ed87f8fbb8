
import numpy as np
import pytest
from helpers import (
    assert_localised,
    drive_e_north_on_grid3,
    drive_from_a_to_b_on_diem,
    robot_at_approach,
    run,
    total_variation,
    true_state,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from qrnav_prob.errors import InputError
from qrnav_prob.estimation import OdometryIncrement, Pose2D, Sighting, SightingOutcome, make_estimator
from qrnav_prob.headings import Heading
from qrnav_prob.payload import parse_payload
from sim.kinematics import unicycle_step


def pf_for(model, seed=1, **kw):
    return make_estimator("pf", model, np.random.default_rng(seed), **kw)


def test_converges_from_global_on_diem(diem):
    pf = pf_for(diem)
    assert pf.belief().global_uncertainty and pf.belief().probability < 0.2
    *_, robot = drive_from_a_to_b_on_diem(diem, pf)
    assert true_state(diem, robot.pose) == ("B", Heading.EAST)
    assert_localised(diem, pf, robot, p_min=0.9, tol_m=0.3)


def test_equally_consistent_signs_keep_both_modes_until_evidence_separates(grid3):
    pf = pf_for(grid3, seed=2)
    ex = make_estimator("exact", grid3, np.random.default_rng(2))
    robot = robot_at_approach(grid3, pf.sensor, "A", Heading.SOUTH, seed=102)
    run([pf, ex], robot.look(1))
    run([pf, ex], robot.drive_to(0.0, 0.0))
    # the corner A and the T-junction B look the same from here: the exact filter splits evenly
    d_ex, d_pf = ex.belief().distribution, pf.belief().distribution
    a, b = grid3.state_number("A", Heading.SOUTH), grid3.state_number("B", Heading.SOUTH)
    assert d_ex[a] == pytest.approx(0.5, abs=0.02) and d_ex[b] == pytest.approx(0.5, abs=0.02)
    assert d_pf[a] > 0.25 and d_pf[b] > 0.25 and d_pf[a] + d_pf[b] > 0.95
    # driving on east, A's world shows B's signs, B's world C's: the evidence separates them
    run([pf, ex], robot.drive_to(3.0, 0.0))
    run([pf, ex], robot.drive_to(8.6, 0.0))
    truth = true_state(grid3, robot.pose)
    for est in (pf, ex):
        bel = est.belief()
        assert (bel.node, bel.heading) == (truth[0], truth[1].name) and bel.probability > 0.9


@pytest.mark.parametrize("same_place", [False, True])
def test_after_release_the_old_node_is_not_assumed(diem, same_place):
    pf = pf_for(diem, seed=3)
    lifted_at = "G" if same_place else "C"
    x, y = diem.approach_point(lifted_at, Heading.NORTH)
    pf.set_pose(Pose2D(x, y, 0.0), np.diag([0.01, 0.01, 0.001]))
    assert pf.belief().node == lifted_at
    pf.kidnapped()
    assert not pf.belief().converged
    pf.released()
    assert pf.belief().global_uncertainty and pf.belief().probability < 0.2
    node, heading = "G", Heading.WEST  # put down in G's hall either way
    robot = robot_at_approach(diem, pf.sensor, node, heading, seed=13)
    run([pf], robot.look(1))
    run([pf], robot.turn_to(robot.pose[2] + 0.4))
    run([pf], robot.turn_to(robot.pose[2] - 0.8))
    run([pf], robot.drive_to(*diem.nodes[node].centre))
    b = pf.belief()
    node_mass = b.distribution.reshape(-1, 4).sum(1)[diem.node_names.index(node)]
    assert b.node == node and node_mass > 0.6


def test_odometry_while_lifted_is_ignored(diem):
    pf = pf_for(diem)
    pf.set_pose(Pose2D(-10.0, 0.3, 0.0), np.diag([0.01, 0.01, 0.001]))
    before = pf.poses.copy()
    pf.kidnapped()
    pf.predict(OdometryIncrement(Pose2D(0, 0, 0), Pose2D(1.0, 0, 0), 0.0, 4.0))
    assert np.array_equal(pf.poses, before)
    assert pf.update(Sighting("LEFT", 1.0, 0.0, 0.02, 0.01)) is SightingOutcome.LIFTED


def test_seeded_runs_are_identical(grid3):
    out = []
    for _ in range(2):
        pf = pf_for(grid3, seed=5)
        drive_e_north_on_grid3(grid3, pf)
        out.append((pf.poses.copy(), pf.weights.copy()))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


def test_garbage_and_unknown_payloads_never_move_the_belief(diem):
    pf = pf_for(diem)
    pf.set_pose(Pose2D(-10.0, 0.3, 0.0), np.diag([0.04, 0.04, 0.01]))
    before = pf.belief().distribution.copy()
    poses = pf.poses.copy()
    for text in ("hello", "12345", "LEFT\x00", "X" * 200, "Q9:STOP"):
        outcome = pf.update(Sighting(text, 1.0, 0.0, 0.02, 0.01))
        assert outcome in (SightingOutcome.NOT_A_SIGN, SightingOutcome.UNKNOWN_SIGN)
    assert np.array_equal(pf.poses, poses) and np.array_equal(pf.belief().distribution, before)


def test_bad_records_are_refused_and_leave_the_belief_unchanged(diem):
    pf = pf_for(diem)
    pf.set_pose(Pose2D(-10.0, 0.3, 0.0), np.diag([0.04, 0.04, 0.01]))
    poses, weights = pf.poses.copy(), pf.weights.copy()
    with pytest.raises(InputError):
        pf.predict(OdometryIncrement(Pose2D(0, 0, 0), Pose2D(float("nan"), 0, 0), 0, 1))
    with pytest.raises(InputError):
        pf.predict(OdometryIncrement(Pose2D(0, 0, 0), Pose2D(50.0, 0, 0), 0, 1))
    with pytest.raises(InputError):
        pf.predict((0.1, 0.0, 0.0))  # not a record
    with pytest.raises(InputError):
        pf.update(Sighting("LEFT", float("inf"), 0.0, 0.02, 0.01))
    with pytest.raises(InputError):
        pf.set_pose(Pose2D(0, 0, 0), np.full((3, 3), np.nan))
    assert np.array_equal(pf.poses, poses) and np.array_equal(pf.weights, weights)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(-0.3, 0.3), st.floats(-1.0, 1.0), st.floats(0.05, 5.0), st.floats(-0.6, 0.6),
                          st.sampled_from(["LEFT", "RIGHT", "STRAIGHTON", "GOBACK", "STOP", "junk"])),
                min_size=1, max_size=12), st.integers(0, 1000))
def test_weights_stay_finite_and_normalised(grid3, steps, seed):
    pf = make_estimator("pf", grid3, np.random.default_rng(seed), n_particles=200)
    pose, t = np.zeros(3), 0.0
    for v, w, rng_m, bearing, payload in steps:
        new = unicycle_step(pose, v, w, 1.0)
        pf.predict(OdometryIncrement(Pose2D(*pose), Pose2D(*new), t, t + 1.0))
        pose, t = new, t + 1.0
        pf.update(Sighting(payload, rng_m, bearing, 0.05, 0.02, sign_yaw_rad=0.3))
        assert np.all(np.isfinite(pf.weights)) and np.all(pf.weights >= 0)
        assert pf.weights.sum() == pytest.approx(1.0) and np.all(np.isfinite(pf.poses))
        b = pf.belief()
        assert b.distribution.sum() == pytest.approx(1.0) and np.all(np.isfinite(b.covariance))


@pytest.mark.parametrize("recovery, contradiction, caught", [
    (True, False, True),  # augmented MCL alone catches it
    (False, True, True),  # the contradiction check alone (two sightings the belief cannot explain) catches it
    (False, False, False),  # neither: the belief stays where it was
])
def test_an_unannounced_kidnap_is_caught(diem, recovery, contradiction, caught):
    from qrnav_prob.estimation.base import EstimatorConfig

    # every 0.1 rad of the turns below a sighting (the mechanisms under test, not the fusion rate)
    config = EstimatorConfig(contradiction_sightings=2 if contradiction else 50, sighting_min_d=0.1,
                             sighting_min_a=0.1)
    pf = make_estimator("pf", diem, np.random.default_rng(7), config, recovery_enabled=recovery)
    x, y = diem.approach_point("C", Heading.NORTH)
    robot = robot_at_approach(diem, pf.sensor, "C", Heading.NORTH, seed=77)
    pf.set_pose(Pose2D(x, y, 0.0), np.diag([0.01, 0.01, 0.001]))
    run([pf], robot.look(3))
    # silently carried to G's hall, facing WEST (nobody calls kidnapped()/released())
    gx, gy = diem.approach_point("G", Heading.WEST)
    robot.pose = np.array([gx, gy, diem.heading_yaw(Heading.WEST)])
    for _ in range(15):  # w_fast must fall below recovery_ratio * w_slow before it injects
        run([pf], robot.turn_to(robot.pose[2] + 0.3))
        run([pf], robot.turn_to(robot.pose[2] - 0.3))
    run([pf], robot.drive_to(*diem.nodes["G"].centre))
    assert (pf.belief().node == "G") == caught
    assert (pf.contradictions > 0) == contradiction


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_approaching_a_sign_while_localised_injects_nothing(diem, seed):
    """Augmented MCL must not mistake sharper sightings (closing in on a sign from 2.5 m) for a kidnap."""
    from sim.bench.estimator import _tracking_setup

    start, steps = _tracking_setup(diem, seed=seed)
    pf = pf_for(diem, seed=seed)
    pf.set_pose(Pose2D(*start), np.diag([0.02, 0.02, 0.005]))
    for odom, z in steps:
        pf.predict(odom)
        pf._fused_here.clear()  # a full update at every step
        pf.update(z)
    assert pf.injected == 0 and pf.belief().probability > 0.9


def test_tracks_a_drive_within_tolerance(any_map):
    pf = pf_for(any_map, seed=9)
    node, heading = any_map.arrival_states()[3]
    robot = robot_at_approach(any_map, pf.sensor, node, heading, seed=99)
    x, y = robot.pose[:2]
    pf.set_pose(Pose2D(x, y, robot.pose[2]), np.diag([0.05, 0.05, 0.01]))
    errors = []
    run([pf], robot.drive_to(*any_map.nodes[node].centre), on_sighting=lambda: errors.append(
        np.hypot(*(pf.belief().mean[:2] - robot.pose[:2]))))
    assert errors and max(errors) < 0.1  # measured 0.008 (DIEM) and 0.014 m (GRID3)


@pytest.mark.parametrize("reference", ["exact", "pf20000"])
def test_pf_agrees_with_the_reference(any_map, reference):
    """Total variation distance of the (node, heading) distributions, PF (2000) vs a reference, at every sighting.

    Issue target: 0.05 throughout. The references: the exact grid filter, and
    a 20000 particle PF (which would share a bias of the PF's). On DIEM the
    grid is 0.05 m: its own error there is resolution, shown by the
    convergence in cell size on this drive (C/SOUTH onto D/EAST, PF seed 4):
    against a 0.025 m grid, the 0.1 m grid is off by up to 0.159 (it ends at
    D/EAST 0.996), 0.05 m by 0.039 and the PF by 0.035 (0.871 vs 0.852: the
    PF is not overconfident). The 0.1 m grid's cells are wider than what a
    sighting at 0.5 m pins down; on GRID3 it is within 0.01 of a 0.05 m one.
    """
    pf = pf_for(any_map, seed=4)
    cell_m = 0.05 if any_map.name == "DIEM" else 0.1
    ex = (make_estimator("exact", any_map, np.random.default_rng(4), cell_m=cell_m) if reference == "exact"
          else pf_for(any_map, seed=40, n_particles=20000))
    node, heading = any_map.arrival_states()[5]
    robot = robot_at_approach(any_map, pf.sensor, node, heading, seed=44)
    tv = []
    run([pf, ex], robot.look(1), on_sighting=lambda: tv.append(total_variation(pf, ex)))
    assert tv and tv[-1] <= 0.05
    cx, cy = any_map.nodes[node].centre
    run([pf, ex], robot.drive_to(cx, cy), on_sighting=lambda: tv.append(total_variation(pf, ex)))
    for onward in (heading.turned(1), heading.turned(-1), heading):
        if any_map.neighbour(node, onward):
            break
    yaw = any_map.heading_yaw(onward)
    far = any_map.nodes[any_map.neighbour(node, onward)].centre
    run([pf, ex], robot.drive_to(cx + 0.6 * (far[0] - cx), cy + 0.6 * (far[1] - cy)),
        on_sighting=lambda: tv.append(total_variation(pf, ex)))
    assert any_map.free.contains(*robot.pose[:2]) and abs(robot.pose[2] - yaw) < 0.2
    truth = true_state(any_map, robot.pose)
    assert (pf.belief().node, pf.belief().heading) == (truth[0], truth[1].name)
    assert len(tv) >= 15 and tv[-1] <= 0.05
    assert max(tv) <= 0.05


def test_the_put_down_cloud_comes_back_to_n_particles_after_settle_sightings(grid3):
    """The first sighting's proposal draws are kept for settle_sightings more sightings, then resampled to n."""
    pf = pf_for(grid3, seed=6, n_particles=500, **{"put_down.settle_sightings": 2})
    robot = robot_at_approach(grid3, pf.sensor, "E", Heading.NORTH, seed=66)
    after = {}  # the cloud's size after each fused sighting (a frame of a sign just fused is not fused again)

    def record():
        after.setdefault(pf.stats["updates"], len(pf.poses))

    run([pf], robot.look(1), on_sighting=record)
    run([pf], robot.drive_to(10.0, 12.0), on_sighting=record)
    sizes = [after[k] for k in sorted(after) if k > 0]
    assert sizes[:3] == [4000, 4000, 500] and set(sizes[3:]) == {500}
    assert np.isclose(pf.weights.sum(), 1.0) and len(pf.weights) == 500
    run([pf], robot.look(1))  # a fresh put-down in the middle of settling starts from n again
    pf.kidnapped()
    pf.released()
    assert len(pf.poses) == 500 and pf.belief().global_uncertainty
    # when the sharp sightings do not come, the large cloud lasts settle_motion_steps odometry updates
    pf = pf_for(grid3, seed=6, n_particles=500, **{"put_down.settle_sightings": 2, "put_down.settle_motion_steps": 3})
    robot = robot_at_approach(grid3, pf.sensor, "E", Heading.NORTH, seed=66)
    run([pf], robot.look(1))
    assert len(pf.poses) == 4000
    for k in range(3):
        pf.predict(OdometryIncrement(Pose2D(0.2 * k, 0, 0), Pose2D(0.2 * (k + 1), 0, 0), k, k + 1.0))
    assert len(pf.poses) == 500 and np.isclose(pf.weights.sum(), 1.0)


def test_resampling_keeps_the_moments_of_rival_modes(grid3):
    """Two compact twin modes: after resampling and kernel jitter each has the mean and covariance it had."""
    pf = pf_for(grid3, seed=7, n_particles=1000)
    rng = np.random.default_rng(70)
    centres = [(*grid3.nodes["A"].centre, 0.0), (*grid3.nodes["C"].centre, 0.0)]
    pf.set_particles(np.concatenate([c + rng.normal(0, [0.08, 0.05, 0.03], (500, 3)) for c in centres]),
                     rng.uniform(0.2, 1.0, 1000))
    states = grid3.state_index(*pf.poses.T)
    before = [(np.average(pf.poses[states == s], axis=0, weights=pf.weights[states == s]),
               np.cov(pf.poses[states == s].T, aweights=pf.weights[states == s], bias=True)) for s in set(states)]
    ancestors = pf.poses.copy()
    pf.resample()
    after_states = grid3.state_index(*pf.poses.T)
    assert len(set(states)) == 2 and set(after_states) == set(states)
    assert not np.isin(pf.poses[:, 0], ancestors[:, 0]).all()  # jittered, not only copies
    for (mean, cov), s in zip(before, set(states), strict=True):
        sel = after_states == s
        # chance alone moves a resampled mean by ~1e-3 here (0.03 / sqrt(500)); the filter's yaw mean is circular
        assert np.average(pf.poses[sel], axis=0, weights=pf.weights[sel]) == pytest.approx(mean, abs=1e-5)
        assert np.cov(pf.poses[sel].T, aweights=pf.weights[sel], bias=True) == pytest.approx(cov, rel=1e-3, abs=1e-9)


def _twin_pose(pf, pose, z):
    """The pose that sees z from another sign with the same payload exactly as ``pose`` sees it from its own."""
    parsed = parse_payload(z.payload)
    idx = pf.sensor.matching(parsed.command, parsed.sign_id)
    own = idx[np.argmax(pf.sensor.per_sign_likelihood(pose[None], z, idx)[0])]
    xy, yaw = pf.sensor.sign_xy, pf.sensor.sign_yaw
    for other in idx[idx != own]:
        turn = yaw[other] - yaw[own]
        c, s = np.cos(turn), np.sin(turn)
        d = pose[:2] - xy[own]
        twin = np.array([xy[other][0] + c * d[0] - s * d[1], xy[other][1] + s * d[0] + c * d[1], pose[2] + turn])
        if pf.map.free.contains(twin[:1], twin[1:2])[0] and pf.sensor.likelihood(twin[None], z, idx)[0] > 0.5 * \
                pf.sensor.likelihood(pose[None], z, idx)[0]:
            return twin
    raise AssertionError("no twin sign sees z alike")


def _gaussian_posterior_mean(pf, mean, cov, z, rng, n=400_000):
    """A mode's posterior mean under z if its prior is the Gaussian (mean, cov): plain importance sampling, large n."""
    draws = rng.multivariate_normal(mean, cov, n)
    parsed = parse_payload(z.payload)
    idx = pf.sensor.matching(parsed.command, parsed.sign_id)
    lik = pf.sensor.likelihood(draws, z, idx) * pf.map.free.contains(draws[:, 0], draws[:, 1])
    return (lik[:, None] * draws).sum(0) / lik.sum()


def _rival_mode_mean_errors(grid3, rival_moments: bool, seeds) -> list[float]:
    """Twin modes at A / C SOUTH see one sighting: how far each mode's posterior mean is from its Gaussian's."""
    errors = []
    for seed in seeds:
        pf = pf_for(grid3, seed=seed, n_particles=1000, **{"rivals.moments": rival_moments})
        robot = robot_at_approach(grid3, pf.sensor, "A", Heading.SOUTH, seed=200 + seed)
        z = next(ev for ev in robot.look(1) if isinstance(ev, Sighting))
        rng = np.random.default_rng(300 + seed)
        centres = [robot.pose.copy(), _twin_pose(pf, robot.pose, z)]
        pf.set_particles(np.concatenate([c + rng.normal(0, [0.15, 0.15, 0.08], (500, 3)) for c in centres]),
                         np.full(1000, 1e-3))
        states = grid3.state_index(*pf.poses.T)
        priors = {s: (np.average(pf.poses[states == s], axis=0, weights=pf.weights[states == s]),
                      np.cov(pf.poses[states == s].T, aweights=pf.weights[states == s], bias=True))
                  for s in set(states) if np.count_nonzero(states == s) > 100}
        assert len(priors) == 2
        pf.update(z)
        after = grid3.state_index(*pf.poses.T)  # (resampling reorders the particles)
        for s, (mean, cov) in priors.items():
            got = np.average(pf.poses[after == s], axis=0, weights=pf.weights[after == s])
            errors.append(float(np.abs(got[:2] - _gaussian_posterior_mean(pf, mean, cov, z, rng)[:2]).max()))
    return errors


def test_rival_modes_take_their_posterior_moments_from_quasi_monte_carlo(grid3):
    """Each twin mode's posterior mean is its Gaussian's, closer than the weighted particles alone give it.

    The particles' chance error (~sigma / sqrt(ESS)) is what later sightings
    turn into mass for one twin; measured (seeds 0-5): median 1.8 mm with the
    quasi-Monte Carlo moments, 8.2 mm without (worst 3.5 vs 14 mm).
    """
    with_qmc = _rival_mode_mean_errors(grid3, True, range(6))
    without = _rival_mode_mean_errors(grid3, False, range(6))
    assert np.median(with_qmc) < 0.5 * np.median(without) and max(with_qmc) < 0.006


def test_tracked_rival_gaussians_move_as_the_motion_model_moves_them(grid3):
    """The linearised odometry model's mean and covariance are the sampled model's (200000 draws)."""
    from qrnav_prob.estimation.motion import sample_motion
    from qrnav_prob.estimation.rivals import TrackedRivals

    pf = pf_for(grid3, seed=8)
    k = grid3.n_states + 1
    mean, cov = np.zeros((k, 3)), np.zeros((k, 3, 3))
    mean[3], cov[3] = (1.0, 2.0, 0.4), np.diag([0.01, 0.004, 0.002])
    compact = np.zeros(k, bool)
    compact[3] = True
    pf.rivals.tracked = TrackedRivals(np.full(pf.n, 3), k, compact, mean, cov)
    pf.rivals.predict(0.3, 0.5, -0.2)
    new_mean, new_cov = pf.rivals.tracked.mean, pf.rivals.tracked.cov
    rng = np.random.default_rng(9)
    moved = sample_motion(rng.multivariate_normal(mean[3], cov[3], 200_000), 0.3, 0.5, -0.2, pf.config.motion, rng)
    assert new_mean[3] == pytest.approx(moved.mean(0), abs=2e-3)
    assert new_cov[3] == pytest.approx(np.cov(moved.T), rel=0.05, abs=2e-5)


def _twin_share_error(grid3, rival_tracking: bool, seed: int) -> float:
    """Two congruent clouds, in the west and the middle column, driven north: max |west mass - 1/2| on the way."""
    from sim.scripted import ScriptedRobot

    pf = pf_for(grid3, seed=seed, **{"rivals.tracking": rival_tracking})
    shape = np.random.default_rng(100 + seed).normal(0, [0.1, 0.1, 0.03], (1000, 3))
    pf.set_particles(np.concatenate([(0.0, 2.0, np.pi / 2) + shape, (10.0, 2.0, np.pi / 2) + shape]),
                     np.full(2000, 1 / 2000))
    robot = ScriptedRobot((0.0, 2.0, np.pi / 2), grid3, np.random.default_rng(200 + seed))
    errors = []
    for ev in robot.drive_to(0.0, 18.0):
        if isinstance(ev, Sighting):
            pf.update(ev)
            errors.append(abs(pf.weights[pf.poses[:, 0] < 5].sum() - 0.5))
        else:
            pf.predict(ev)
    assert len(errors) > 20
    return max(errors)


def test_twin_modes_keep_their_equal_masses(grid3):
    """The map is symmetric along the drive, so the exact belief stays 1/2 : 1/2 (the long bench drive: 0.500).

    Twin clouds that start congruent draw the same noise (common random numbers by rank within a mode), so they
    stay congruent through motion, resampling and jitter, until a last-bit difference of their coordinates (10 m
    apart) lands a particle on the other side of a raster cell. Measured (seeds 0-5, 30 sightings, 8 m between the
    two signs): max deviation under 1e-6 in 4-5 of 6 seeds, worst 0.0008 (tracked) and 0.009 (untracked);
    with independent draws per particle it was up to 0.24 (seed 2: the first sighting after the 8 m drive, sharp
    against the clouds' spread, judged each twin on its own ~110 effective particles).
    """
    for tracking in (True, False):
        errors = [_twin_share_error(grid3, tracking, seed) for seed in range(6)]
        assert np.median(errors) < 1e-4 and max(errors) < 0.05, (tracking, errors)


