"""The compiled kernels compute what the numpy code they replaced computed (that code is kept here as the reference)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from qrnav_prob import kernels
from qrnav_prob.angles import wrap
from qrnav_prob.estimation import modes
from qrnav_prob.estimation.motion import MotionModelConfig, sample_motion, standard_normal
from qrnav_prob.estimation.scan_model import ScanModel, ScanModelConfig, endpoint_cells
from qrnav_prob.freespace import Corridor, raster_flat_index
from qrnav_prob.records import Scan


def reference_clearances(free, x, y, angles, max_m):
    d = np.arange(0.0, max_m, free.resolution)
    ok = np.take(free.raster.ravel(), raster_flat_index(x + np.multiply.outer(np.cos(angles), d),
                                                         y + np.multiply.outer(np.sin(angles), d), free.x_min,
                                                         free.y_min, free.resolution, free.width, free.height))
    first_bad = np.argmin(ok, 1)
    ray_free = ok[np.arange(len(angles)), first_bad]
    return np.where(ray_free, float(max_m), d[first_bad])


def reference_segment_clear(free, a, b, step):
    length = np.linalg.norm(b - a, axis=1)
    k = int(np.ceil(np.max(length, initial=0.0) / step)) + 1
    t = np.linspace(0.0, 1.0, max(k, 2))
    pts = a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]
    return free.contains(pts[..., 0], pts[..., 1]).all(axis=1)


def reference_free_along(scan, angles, half_width):
    ok = np.isfinite(scan.ranges) & (scan.ranges < scan.max_range_m)
    if not ok.any():
        return np.full(len(angles), scan.max_range_m)
    px = scan.ranges[ok] * np.cos(scan._angles[ok])
    py = scan.ranges[ok] * np.sin(scan._angles[ok])
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    forward = px[None, :] * c + py[None, :] * s
    lateral = py[None, :] * c - px[None, :] * s
    inside = (forward > 0) & (np.abs(lateral) < half_width)
    return np.where(inside, forward, scan.max_range_m).min(1)


@pytest.mark.parametrize("seed", range(5))
def test_ray_clearances_are_the_numpy_march(any_map, seed):
    rng = np.random.default_rng(seed)
    free = any_map.free
    angles = np.linspace(-np.pi, np.pi, 181)
    for x, y in free.sample(20, rng):
        for max_m in (3.0, 12.0):
            got = free.clearances(x, y, angles, max_m)
            assert np.array_equal(got, reference_clearances(free, x, y, angles, max_m))
    off = free.clearances(free.x_min - 5.0, free.y_min - 5.0, angles, 3.0)  # off the raster: blocked at once
    assert np.array_equal(off, reference_clearances(free, free.x_min - 5.0, free.y_min - 5.0, angles, 3.0))


def test_ray_skips_are_the_chessboard_distance_less_one(any_map):
    """FreeSpace.ray_skips: scipy's chessboard transform (off the raster not free), D - 1 clipped to 1..255 on
    free cells, 0 on the others."""
    from scipy.ndimage import distance_transform_cdt

    free = any_map.free
    d = distance_transform_cdt(np.pad(free.raster, 1), metric="chessboard")[1:-1, 1:-1]
    want = np.where(free.raster, np.clip(d - 1, 1, 255), 0).ravel()
    assert free.ray_skips.dtype == np.uint8 and np.array_equal(free.ray_skips, want) and want.max() > 10


def test_ray_skips_never_jump_a_wall():
    """Rays through ragged free space (thin walls, single cells) stop where the full march stops."""
    from qrnav_prob.freespace import FreeSpace

    rng = np.random.default_rng(3)
    free = FreeSpace([Corridor("a", np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 4.0], [0.0, 4.0]]))], 0.05)
    holes = rng.random(free.raster.shape) < 0.01  # lone blocked cells a skip could step over
    free.raster[holes] = False
    free._raster_flat = free.raster.ravel()
    angles = np.linspace(-np.pi, np.pi, 721)
    for x, y in free.sample(40, rng):
        assert np.array_equal(free.clearances(x, y, angles, 8.0), reference_clearances(free, x, y, angles, 8.0))


@pytest.mark.parametrize("seed", range(5))
def test_segments_are_the_numpy_samples(any_map, seed):
    rng = np.random.default_rng(seed)
    free = any_map.free
    a, b = free.sample(200, rng), free.sample(200, rng)
    b[:100] = a[:100] + rng.normal(0, 1.0, (100, 2))  # short ones too, some leaving free space
    for step in (None, 0.05, 0.3):
        got = free.segment_clear(a, b, step)
        assert np.array_equal(got, reference_segment_clear(free, a, b, step or free.resolution))
    # a NaN end (the numpy code raised ValueError on it): not clear, and the others still answered
    nan = free.segment_clear(np.array([[np.nan, 0.0], a[0]]), np.array([[1.0, 1.0], a[0]]))
    assert nan.tolist() == [False, bool(free.contains(*a[0]))]


@pytest.mark.parametrize("seed", range(5))
def test_free_along_is_the_numpy_band(seed):
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.1, 14.0, 360)
    ranges[rng.random(360) < 0.1] = np.inf
    ranges[rng.random(360) < 0.05] = np.nan
    scan = Scan(-np.pi, 2 * np.pi / 360, ranges, 12.0)
    angles = rng.uniform(-np.pi, np.pi, 16)
    for half_width in (0.05, 0.22, 1.0):
        assert np.array_equal(scan.free_along(angles, half_width), reference_free_along(scan, angles, half_width))
    for half_width in (0.05, 0.22, 1.0):  # asked again: the answers kept per question, read-only, not mixed up
        again = scan.free_along(angles, half_width)
        assert np.array_equal(again, reference_free_along(scan, angles, half_width)) and not again.flags.writeable
        assert np.array_equal(scan.free_along(angles[:3], half_width), reference_free_along(scan, angles[:3],
                                                                                            half_width))
    empty = Scan(0.0, 0.1, np.full(10, np.inf), 12.0)
    assert np.array_equal(empty.free_along(angles, 0.2), np.full(16, 12.0))


@pytest.mark.parametrize("seed", range(3))
def test_a_scans_ranges_and_returns_are_the_numpy_masks(seed):
    """Scan keeps inf and beyond-range beams as max range and negative ones as NaN, and its returns (finite,
    short of max range) as points: the numpy masks it used, value for value (``kernels.scan_returns``)."""
    rng = np.random.default_rng(seed)
    raw = rng.uniform(-1.0, 14.0, 360)
    for value, share in ((np.inf, 0.1), (-np.inf, 0.02), (np.nan, 0.05), (12.0, 0.02)):
        raw[rng.random(360) < share] = value
    before = raw.copy()
    scan = Scan(-np.pi, 2 * np.pi / 360, raw, 12.0)
    assert np.array_equal(raw, before, equal_nan=True)  # (the caller's array is left as it was)
    r = np.where(np.isinf(raw) | (raw > 12.0), 12.0, raw)
    r = np.where(r < 0, np.nan, r)
    ok = np.isfinite(r) & (r < 12.0)
    angles = wrap(-np.pi + 2 * np.pi / 360 * np.arange(360))
    assert np.array_equal(scan.ranges, r, equal_nan=True) and np.isnan(scan.ranges).sum() > 10
    assert np.array_equal(scan.points[0], r[ok] * np.cos(angles)[ok])
    assert np.array_equal(scan.points[1], r[ok] * np.sin(angles)[ok])


def reference_moments(poses, weights, groups, k):
    """estimation.modes.moments as numpy computed it before the kernel."""
    from qrnav_prob.angles import wrap

    w = weights + 1e-300
    mass = np.bincount(groups, w, k)
    count = np.bincount(groups, minlength=k)
    inv = 1.0 / np.maximum(mass, 1e-300)
    x, y, t = poses[:, 0], poses[:, 1], poses[:, 2]
    t32 = t.astype(np.float32)
    mean = np.column_stack([np.bincount(groups, w * x, k) * inv, np.bincount(groups, w * y, k) * inv,
                            np.arctan2(np.bincount(groups, w * np.sin(t32), k),
                                       np.bincount(groups, w * np.cos(t32), k))])
    d = (x - mean[groups, 0], y - mean[groups, 1], wrap(t - mean[groups, 2]))
    wd = [w * di for di in d]
    cov = np.empty((k, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = np.bincount(groups, wd[a] * d[b], k) * inv
    return mass, count, mean, cov


@pytest.mark.parametrize("seed", range(3))
def test_mode_moments_are_the_numpy_bincounts(seed):
    from qrnav_prob.estimation.modes import moments

    rng = np.random.default_rng(seed)
    poses = np.asfortranarray(np.column_stack([rng.normal(0, 3, 3000), rng.normal(0, 3, 3000),
                                               rng.uniform(-np.pi, np.pi, 3000)]))
    weights = rng.random(3000)
    weights /= weights.sum()
    groups = rng.integers(0, 9, 3000)
    groups[:10] = 11  # a group past the rest, and groups 9, 10 empty
    for got, want in zip(moments(poses, weights, groups, 12), reference_moments(poses, weights, groups, 12),
                         strict=True):
        assert np.allclose(got, want, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_the_gates_counting_pass_counts_the_pairs_the_gates_emit(any_map, seed):
    """Past kernels.DIRECT_PAIRS candidates (a grid filter's cells) gate_pairs sizes its outputs by a counting
    pass: it must count exactly the pairs the emitting pass finds, or pairs are lost (or garbage kept)."""
    from qrnav_prob import kernels
    from qrnav_prob.estimation.likelihood import SightingModel

    view = SightingModel(any_map).visibility
    rng = np.random.default_rng(seed)
    x0, x1 = any_map.free.x_min, any_map.free.x_min + any_map.free.width * any_map.free.resolution
    y0, y1 = any_map.free.y_min, any_map.free.y_min + any_map.free.height * any_map.free.resolution
    n = 5000
    x = rng.uniform(x0, x1, n).astype(np.float32)
    y = rng.uniform(y0, y1, n).astype(np.float32)
    t = rng.uniform(-np.pi, np.pi, n).astype(np.float32)
    signs = np.arange(len(any_map.signs))
    args = (x, y, np.cos(t), np.sin(t), view._sign_xy32[signs, 0], view._sign_xy32[signs, 1],
            view._sign_normal32[signs, 0], view._sign_normal32[signs, 1], view.max_range**2, view._tan_half_fov,
            view._cos_readable_sq)
    got = view.gated_pairs(x, y, t, signs)
    assert got is not None and len(got.rows) > 100  # the test means something: many pairs pass
    assert kernels._count_gated(*args) == len(got.rows)


def reference_sample_motion(poses, rot1, trans, rot2, cfg, rng, strata, scales):
    """``motion.sample_motion`` as numpy expressions (before its motion kernel)."""
    sd_rot1, sd_trans, sd_rot2 = (np.sqrt(v) for v in cfg.variances(rot1, trans, rot2))
    sd_rot1, sd_trans, sd_rot2 = float(sd_rot1), float(sd_trans), float(sd_rot2)
    if strata is None:
        noise = standard_normal(rng, 3, len(poses))
    else:
        noise = standard_normal(rng, 3, int(strata.max()) + 1)[:, strata]
    if scales is None:
        heading = poses[:, 2] + (rot1 + sd_rot1 * noise[0])
        tr = trans + sd_trans * noise[1]
        turn2 = rot2 + sd_rot2 * noise[2]
    else:
        turn = 1.0 + scales[:, 1]
        heading = poses[:, 2] + (rot1 * turn + sd_rot1 * noise[0])
        tr = trans * (1.0 + scales[:, 0]) + sd_trans * noise[1]
        turn2 = rot2 * turn + sd_rot2 * noise[2]
    direction = heading.astype(np.float32)
    out = np.empty_like(poses)
    out[:, 0] = poses[:, 0] + tr * np.cos(direction)
    out[:, 1] = poses[:, 1] + tr * np.sin(direction)
    out[:, 2] = wrap(heading + turn2)
    return out


@pytest.mark.parametrize("seed", range(40))
def test_sampled_motion_is_the_numpy_expressions(seed):
    """Same draws, same float32 / float64 steps: the yaw bit for bit, the positions to the float32 trigonometry
    (the kernel's cos / sin of the direction are within 3e-7 of numpy's)."""
    r = np.random.default_rng(seed)
    n = int(r.integers(1, 3000))
    poses = np.column_stack([r.uniform(-50, 50, n), r.uniform(-50, 50, n), r.uniform(-np.pi, np.pi, n)])
    strata = None if seed % 3 == 0 else np.sort(r.integers(0, max(1, n // 2), n))
    scales = None if seed % 2 == 0 else r.standard_normal((n, 2)) * 0.03
    rot1, trans, rot2 = float(r.normal(0, 0.3)), float(r.uniform(-0.5, 1.0)), float(r.normal(0, 0.3))
    cfg = MotionModelConfig(scale_sigma=0.03, turn_scale_sigma=0.02)
    got = sample_motion(poses, rot1, trans, rot2, cfg, np.random.default_rng(seed), strata, scales)
    want = reference_sample_motion(poses, rot1, trans, rot2, cfg, np.random.default_rng(seed), strata, scales)
    assert np.array_equal(got[:, 2], want[:, 2])
    moved = np.hypot(*(want[:, :2] - poses[:, :2]).T)
    assert np.all(np.abs(got[:, :2] - want[:, :2]) <= 1e-6 * moved[:, None] + 2e-8)  # (float32 products: ~1 ulp)


def reference_affine(offset, matrices, mode, v, per_particle_offset=False):
    """[offset + M v] per particle, axis by axis (the numpy code ``kernels.affine_in_free`` replaced)."""
    out = []
    for a in range(3):
        acc = offset[:, a].copy() if per_particle_offset else offset[mode, a]
        for b in range(3):
            coef = matrices[:, a, b]
            if coef.any():
                acc += coef[mode] * v[b]
        out.append(acc)
    return out


def reference_move_in_free(poses, targets, moved, free):
    ok = free.contains(moved[0], moved[1])
    for axis in range(3):
        poses[targets[ok], axis] = moved[axis][ok]
    poses[:, 2] = wrap(poses[:, 2])


def reference_jitter_modes(poses, weights, old_poses, old_w, old_states, new_states, n_states, bandwidth_n, free, rng,
                           ranks):
    k = n_states + 1
    old_c, new_c = modes.groups_of(old_states, n_states), modes.groups_of(new_states, n_states)
    _, count, mean, cov = modes.moments(old_poses, old_w, old_c, k)
    is_compact = modes.compact(count, cov)
    if not is_compact.any():
        return
    n_eff = bandwidth_n * count / len(old_states) if bandwidth_n else np.bincount(new_c, minlength=k)
    h = (4.0 / (np.maximum(n_eff, 1.0) * 5.0)) ** (1.0 / 7.0)
    chol = modes.cholesky(cov)  # (held to numpy's by its own test)
    targets = np.nonzero(is_compact[new_c])[0]
    c = new_c[targets]
    if ranks is None:
        noise = standard_normal(rng, 3, len(targets))
    else:
        noise = standard_normal(rng, 3, int(ranks.max()) + 1)[:, ranks[targets]]
    reference_move_in_free(poses, targets, reference_affine(poses[targets], chol * h[:, None, None], c, noise, True),
                           free)
    if np.count_nonzero(is_compact) > 1:
        live = np.nonzero(is_compact)[0]
        slot = np.full(k, -1)
        slot[live] = np.arange(len(live))
        j = slot[c]
        sub = poses[targets]
        _, _, now_mean, now_cov = modes.moments(sub, weights[targets], j, len(live))
        gain = chol[live] @ np.linalg.inv(modes.cholesky(now_cov))
        d = (sub[:, 0] - now_mean[j, 0], sub[:, 1] - now_mean[j, 1], wrap(sub[:, 2] - now_mean[j, 2]))
        reference_move_in_free(poses, targets, reference_affine(mean[live], gain, j, d), free)


@pytest.mark.parametrize("seed", range(12))
def test_mode_jitter_is_the_numpy_affine_moves_bit_for_bit(any_map, seed):
    """One to four clouds, some at a wall: the kernel moves, refuses and restores as the numpy code did."""
    r = np.random.default_rng(seed)
    n, k = int(r.integers(50, 3000)), 1 + seed % 4
    label = r.integers(0, k, n)
    xy = any_map.free.sample(k, r)[label] + r.normal(0, 0.1, (n, 2))
    old_poses = np.column_stack([xy, r.uniform(-np.pi, np.pi, k)[label] + r.normal(0, 0.05, n)])
    old_w = r.random(n) / n
    states = any_map.state_index(old_poses[:, 0], old_poses[:, 1], old_poses[:, 2])
    keep = r.integers(0, n, n)
    ranks = None if seed % 2 else modes.ranks_within(modes.groups_of(states[keep], any_map.n_states))
    got, want = old_poses[keep].copy(), old_poses[keep].copy()
    args = (old_poses, old_w, states, states[keep], any_map.n_states, None if seed % 3 else n // 2, any_map.free)
    modes.jitter_modes(got, np.full(n, 1.0 / n), *args, np.random.default_rng(seed), ranks)
    reference_jitter_modes(want, np.full(n, 1.0 / n), *args, np.random.default_rng(seed), ranks)
    assert np.array_equal(got, want)
    assert np.mean(np.any(got != old_poses[keep], axis=1)) > 0.2  # the kernel did move them (not only walls)


def _numpy_state_index(model, x, y, yaw):
    """The numpy look-up ``kernels.state_index`` replaced: nearest heading, the label raster's flat take."""
    h = model.heading_of_yaw(yaw)
    flat = model.free.flat_index(np.asarray(x, float), np.asarray(y, float))
    node = np.take(model._labels_flat, flat + h * (model.free.width * model.free.height))
    return np.where(node >= 0, node * 4 + h, -1)


@pytest.mark.parametrize("seed", range(6))
def test_state_index_is_the_numpy_lookup(any_map, seed):
    """Poses on and off the raster, yaws on the heading boundaries (45 deg), float32 inputs, 2-D and scalar
    shapes, NaN and infinities: the same states, dtype and shape."""
    rng = np.random.default_rng(seed)
    f = any_map.free
    n = int(rng.integers(1, 4000))
    x = rng.uniform(f.x_min - 5.0, f.x_min + f.width * f.resolution + 5.0, n)
    y = rng.uniform(f.y_min - 5.0, f.y_min + f.height * f.resolution + 5.0, n)
    yaw = rng.uniform(-10.0, 10.0, n)
    yaw[:4] = any_map.north_yaw + np.array([0.25, -0.25, 0.75, 1.0]) * np.pi
    x[:3], yaw[4:7] = (np.nan, np.inf, -np.inf), (np.nan, np.inf, -np.inf)
    cases = [(x, y, yaw), (x.astype(np.float32), y, yaw.astype(np.float32)),
             (x[:60].reshape(6, 10), y[:60].reshape(6, 10), yaw[:60].reshape(6, 10)), (x[7], y[7], yaw[7])]
    for args in cases:
        with np.errstate(invalid="ignore"):  # (numpy's cast of NaN to int warns)
            want = _numpy_state_index(any_map, *args)
        got = any_map.state_index(*args)
        assert np.array_equal(got, want) and got.dtype == want.dtype and np.shape(got) == np.shape(want)


@pytest.mark.parametrize("seed", range(6))
def test_ranks_within_groups_are_the_stable_argsort_ranks(seed):
    rng = np.random.default_rng(seed)
    groups = rng.integers(0, int(rng.integers(1, 60)), int(rng.integers(1, 5000)))
    order = np.argsort(groups, kind="stable")
    starts = np.r_[0, np.flatnonzero(np.diff(groups[order])) + 1]
    want = np.empty(len(groups), np.int64)
    want[order] = np.arange(len(groups)) - np.repeat(starts, np.diff(np.r_[starts, len(groups)]))
    assert np.array_equal(modes.ranks_within(groups), want)
    assert len(modes.ranks_within(np.zeros(0, np.int64))) == 0


@pytest.mark.parametrize("yaw", [(0.3, True), (-0.2, False), (None, False)], ids=["ambiguous", "signed", "no yaw"])
def test_the_fused_likelihood_is_the_pair_terms_summed_bit_for_bit(any_map, yaw):
    """``sighting_likelihood`` (two passes per sign, the first vectorised) against the pair path it fuses:
    ``gate_pairs``, then ``sighting_terms``, summed per pose in the pairs' order; the same floats to the bit."""
    from qrnav_prob import kernels
    from qrnav_prob.estimation.likelihood import SightingModel
    from qrnav_prob.records import Sighting

    sensor = SightingModel(any_map)
    rng = np.random.default_rng(7)
    payload = any_map.signs[0].payload
    z = Sighting(payload, 1.7, 0.25, 0.03, 0.01, yaw[0], 0.05, yaw_ambiguous=yaw[1])
    signs = np.flatnonzero([s.payload == payload for s in any_map.signs])
    implied = sensor.sample_poses(z, signs, 3000, rng)  # many poses that see one of the signs, some that do not
    anywhere = np.column_stack([any_map.free.sample(1000, rng), rng.uniform(-np.pi, np.pi, 1000)])
    x, y, t = np.ascontiguousarray(np.concatenate([implied, anywhere]).T, dtype=np.float32)
    cos_t, sin_t = np.cos(t), np.sin(t)
    gate_args = sensor.visibility.gate_args(signs)
    cos_a, sin_a, density, peak = sensor._density(z, signs)
    rows, kj, d2, u, v, _, visible = kernels.gate_pairs(x, y, cos_t, sin_t, *gate_args)
    terms = kernels.sighting_terms(d2, u, v, cos_t[rows], sin_t[rows], kj, cos_a, sin_a, density)
    total = np.zeros(len(x))
    np.add.at(total, rows, np.where(visible, terms, 0.0))  # in order: pose-major, the signs ascending
    fused = kernels.sighting_likelihood(x, y, cos_t, sin_t, *gate_args, cos_a, sin_a, density, peak, 1e-9)
    assert visible.sum() > 500 and len(signs) >= 2  # many visible pairs, several candidate signs
    assert np.array_equal(fused, 1e-9 + peak * total)


def test_the_pairwise_sum_is_numpys_at_every_size():
    """``pairwise_sum`` (an explicit stack, not recursion) against numpy's sum of a row: sizes where its blocks
    change shape (8, 128, each halving) and beyond, offsets into the array included."""
    from qrnav_prob import kernels

    rng = np.random.default_rng(11)
    for n in [*range(0, 300), 1000, 1023, 4096, 10001, 100003]:
        a = rng.random(n + 3) * 10 ** rng.uniform(-3, 3, n + 3)
        a[::4] = 0.0
        assert kernels.pairwise_sum(a, 2, n) == np.add.reduce(a[2:2 + n]), n


@pytest.mark.parametrize("yaw", [(0.3, True), (None, False)], ids=["ambiguous", "no yaw"])
@pytest.mark.parametrize("single", [False, True], ids=["twins", "one sign"])
def test_sign_responsibilities_are_the_pair_arrays_sums_bit_for_bit(any_map, yaw, single):
    """``SightingModel.responsibilities`` against the numpy association it replaced: the (N, S) per-sign
    likelihood, each row over its sum plus the floor, weighted, summed down the columns (and inside the node
    radius); the same floats to the bit, with one candidate sign (numpy sums that column pairwise) or several."""
    from qrnav_prob.estimation.likelihood import SightingModel
    from qrnav_prob.records import Sighting

    sensor = SightingModel(any_map)
    rng = np.random.default_rng(5)
    payload = any_map.signs[0].payload
    z = Sighting(payload, 1.7, 0.25, 0.03, 0.01, yaw[0], 0.05, yaw_ambiguous=yaw[1])
    signs = np.flatnonzero([s.payload == payload for s in any_map.signs])
    signs = signs[:1] if single else signs
    implied = sensor.sample_poses(z, signs, 3000, rng)
    poses = np.concatenate([implied, np.column_stack([any_map.free.sample(1000, rng),
                                                      rng.uniform(-np.pi, np.pi, 1000)])])
    w = rng.random(len(poses))
    w /= w.sum()
    centres = np.array([any_map.nodes[any_map.signs[k].node].centre for k in signs], float)
    lik = sensor.per_sign_likelihood(poses, z, signs)
    resp = w[:, None] * lik / (lik.sum(1, keepdims=True) + sensor.floor(z))
    near = np.hypot(poses[:, 0:1] - centres[None, :, 0], poses[:, 1:2] - centres[None, :, 1]) <= any_map.node_radius_m
    p, p_near = sensor.responsibilities(poses, w, z, signs, centres, any_map.node_radius_m)
    assert (lik > 0).sum() > 500 and (single or len(signs) >= 2) and 0 < p_near.sum() < p.sum()
    assert np.array_equal(p, resp.sum(0)) and np.array_equal(p_near, (resp * near).sum(0))


def test_within_radius_is_hypots_answer_at_the_boundary_too():
    """kernels._within (the squares, hypot only near the boundary) answers as the compiled hypot(dx, dy) <=
    radius it replaced (libm's, as numpy's: Python's own hypot rounds differently), on and around the circle to
    the last bit."""
    import numba

    from qrnav_prob.kernels import _within

    hypot_within = numba.njit(lambda dx, dy, radius: math.hypot(dx, dy) <= radius)

    rng = np.random.default_rng(2)
    for radius in (0.05, 1.5, 3.0, 40.0):
        for a in rng.uniform(-np.pi, np.pi, 200):
            for d in (radius * (1 - 1e-6), np.nextafter(radius, 0), radius, np.nextafter(radius, 9e9),
                      radius * (1 + 1e-6), radius * 0.3, radius * 3):
                dx, dy = d * np.cos(a), d * np.sin(a)
                assert _within(dx, dy, radius) == hypot_within(dx, dy, radius) == (np.hypot(dx, dy) <= radius)


@pytest.mark.parametrize("beams", [1, 7, 36])
def test_the_scan_likelihood_kernel_sums_the_field_at_numpys_endpoint_cells(any_map, beams):
    rng = np.random.default_rng(beams)
    model = ScanModel(any_map.free, ScanModelConfig(beams=beams))
    poses = np.column_stack([any_map.free.sample(500, rng), rng.uniform(-np.pi, np.pi, 500)])
    poses[:5, :2] = [[np.nan, 0.0], [1e6, -1e6], [-1e6, 1e6], [0.0, np.nan], [any_map.free.x_max, 0.0]]
    scan = Scan(-np.pi, 2 * np.pi / 90, rng.uniform(0.2, 14.0, 90), 12.0)
    px, py = model.endpoints(scan)
    cells = endpoint_cells(any_map.free, poses, px, py)
    expected = model.table[cells].sum(1, dtype=np.float64)
    got = model.log_likelihood(poses, scan) * len(px) / model.cfg.effective_beams
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
    in_order = np.zeros(len(poses))  # each pose's returns added one after the other, as the kernel adds them
    for j in range(cells.shape[1]):
        in_order += model.table[cells[:, j]]
    assert np.array_equal(model.log_likelihood(poses, scan), in_order * (model.cfg.effective_beams / len(px)))
    assert len(px) == min(beams, len(scan.points[0]))


@numba.njit
def _exps(x):
    out = np.empty_like(x)
    for i in range(len(x)):
        out[i] = kernels._exp(x[i])
    return out


@numba.njit
def _logs_and_turns(v):
    log, cos, sin = np.empty_like(v), np.empty_like(v), np.empty_like(v)
    for i in range(len(v)):
        log[i] = kernels._log_unit32(v[i])
        cos[i], sin[i] = kernels._cos_sin_turns32(v[i])
    return log, cos, sin


def test_the_vectorised_exp_is_within_one_ulp_of_libm_and_zero_below_its_subnormals():
    r = np.random.default_rng(0)
    x = np.concatenate([-r.random(200000) * 708.0, -r.random(200000) * 5.0, r.random(20000) * 700.0,
                        [0.0, -0.0, -1e-300, 1e-300, -708.0, 709.0, math.log(2.0), -math.log(2.0)]])
    got, want = _exps(x), np.array([math.exp(v) for v in x])
    assert np.all(np.abs(got - want) <= np.spacing(want))
    assert np.mean(got == want) > 0.8
    assert _exps(np.array([-708.5, -745.0, -1e6, -np.inf])).tolist() == [0.0, 0.0, 0.0, 0.0]


def test_the_float32_log_and_turns_are_libms_to_a_few_ulps():
    r = np.random.default_rng(1)
    v = np.concatenate([r.integers(1, 2**24, 100000) / 2**24, [1.0, 0.5, 0.25, 2.0**-24, math.sqrt(0.5), 0.75]])
    log, cos, sin = _logs_and_turns(v.astype(np.float32))
    want = np.log(v.astype(np.float32).astype(float))
    assert np.all(np.abs(log - want) <= 4e-7 * np.maximum(np.abs(want), 1.0))
    turns = v.astype(np.float32).astype(float)
    assert np.max(np.abs(cos - np.cos(2.0 * np.pi * turns))) < 3e-7
    assert np.max(np.abs(sin - np.sin(2.0 * np.pi * turns))) < 3e-7


def test_box_muller_normals_are_numpys_float64_box_muller_on_the_same_uniforms_to_1e_6():
    """Within 1e-6 of numpy's float64 Box-Muller on numpy's float32 uniforms of the same raw draws, and standard
    normal; the PCG64 draws are whole (the next caller's stream is numpy's)."""
    r = np.random.default_rng(3)
    z = standard_normal(r, 3, 40001)
    u = np.random.default_rng(3).random((2, (3 * 40001 + 1) // 2), dtype=np.float32).astype(float)
    radius = np.sqrt(-2.0 * np.log1p(-u[0]))
    want = np.concatenate([radius * np.cos(2.0 * np.pi * u[1]), radius * np.sin(2.0 * np.pi * u[1])])
    assert z.dtype == np.float32 and z.shape == (3, 40001)
    assert np.max(np.abs(z.ravel() - want[: z.size].astype(np.float32))) <= 1e-6
    flat = z.ravel().astype(float)
    assert abs(flat.mean()) < 0.01 and abs(flat.var() - 1.0) < 0.01
    assert np.mean(np.abs(flat) > 1.96) == pytest.approx(0.05, abs=0.004)
    # the stream goes on as numpy's: both generators have consumed the same raw draws
    skipped = np.random.default_rng(3)
    skipped.bit_generator.random_raw((3 * 40001 + 1) // 2)
    assert r.random() == skipped.random()


def test_normals_from_another_bit_generator_are_standard_normal_float32_too():
    """A Generator on another bit generator has no PCG64 raw draws to split: numpy's uniforms, the same shape."""
    z = standard_normal(np.random.Generator(np.random.Philox(7)), 3, 20001)
    assert z.dtype == np.float32 and z.shape == (3, 20001)
    flat = z.ravel().astype(float)
    assert abs(flat.mean()) < 0.02 and abs(flat.var() - 1.0) < 0.02
    assert np.mean(np.abs(flat) > 1.96) == pytest.approx(0.05, abs=0.005)


def test_pose_choleskys_are_numpys_and_refuse_what_numpy_refuses():
    r = np.random.default_rng(4)
    a = r.normal(size=(500, 3, 3)) * r.uniform(0.01, 1.0, (500, 1, 1))
    cov = a @ a.transpose(0, 2, 1)
    cov[::9] = 0.0  # empty modes: the 1e-10 ridge alone
    want = np.linalg.cholesky(cov + 1e-10 * np.eye(3))
    scale = np.abs(want).max(axis=(1, 2), keepdims=True)  # (an ill-conditioned matrix's last pivot cancels)
    assert np.all(np.abs(modes.cholesky(cov) - want) <= 1e-9 * scale)
    bad = cov.copy()
    bad[7] = -np.eye(3)
    with pytest.raises(np.linalg.LinAlgError):
        modes.cholesky(bad)


def test_position_variances_are_the_weighted_moments():
    r = np.random.default_rng(5)
    x, y, w = r.normal(3.0, 0.4, 2000), r.normal(-1.0, 0.1, 2000), r.random(2000)
    w /= w.sum()
    var_x, var_y = kernels.position_variances(x, y, w)
    assert var_x == pytest.approx(w @ (x * x) - (w @ x) ** 2, rel=1e-9)
    assert var_y == pytest.approx(w @ (y * y) - (w @ y) ** 2, rel=1e-9)
