"""The compiled kernels compute what the numpy code they replaced computed (that code is kept here as the reference)."""

from __future__ import annotations

import numpy as np
import pytest

from qrnav_prob.freespace import raster_flat_index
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
    empty = Scan(0.0, 0.1, np.full(10, np.inf), 12.0)
    assert np.array_equal(empty.free_along(angles, 0.2), np.full(16, 12.0))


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
