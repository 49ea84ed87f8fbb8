import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qrnav_prob.estimation.resampling import (
    effective_sample_size,
    filterpy_systematic,
    state_stratified_resample,
    systematic_resample,
)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=5, max_size=300), st.floats(-1e-3, 1e-3), st.integers(0, 2**31))
def test_resamplers_correct_when_weights_sum_to_one_within_1e_3(raw, skew, seed):
    w = np.array(raw) + 1e-6
    w = w / w.sum() * (1.0 + skew)
    rng = np.random.default_rng(seed)
    for resample in (systematic_resample, filterpy_systematic):
        idx = resample(w, rng)
        assert idx.shape == (len(w),) and idx.min() >= 0 and idx.max() < len(w)
        counts = np.bincount(idx, minlength=len(w))
        # systematic resampling: every count within 1 of its expectation
        assert np.all(np.abs(counts - len(w) * w / w.sum()) < 1.0 + 1e-9)


def test_filterpy_raw_resampler_has_the_defect_we_guard():
    from filterpy.monte_carlo import systematic_resample as raw

    w = np.full(1000, 1.0 / 1000) * (1 - 1e-3)
    np.random.seed(0)  # noqa: NPY002 (filterpy's own global state)
    with pytest.raises(IndexError):
        for _ in range(50):
            raw(w)
    assert len(filterpy_systematic(w, np.random.default_rng(0))) == 1000


def test_state_stratified_keeps_every_state_mass():
    rng = np.random.default_rng(3)
    w = rng.random(1000)
    states = rng.integers(0, 7, 1000)
    idx, new_w = state_stratified_resample(w, states, rng)
    before = np.bincount(states, weights=w / w.sum(), minlength=7)
    after = np.bincount(states[idx], weights=new_w, minlength=7)
    assert len(idx) == 1000 and np.allclose(before, after, atol=1e-12)
    idx, new_w = state_stratified_resample(w, states, rng, n=300)
    assert len(idx) == 300 and np.allclose(np.bincount(states[idx], weights=new_w, minlength=7), before, atol=2e-3)


def test_ess():
    assert effective_sample_size(np.ones(10)) == pytest.approx(10)
    assert effective_sample_size(np.array([1.0, 0, 0, 0])) == pytest.approx(1)


def test_state_stratified_selection_within_a_state_follows_the_weights():
    """Inside a state, particles are drawn in proportion to their weights (not one per state, nor uniformly)."""
    rng = np.random.default_rng(3)
    states = np.array([0, 0, 0, 1, 1])
    w = np.array([0.45, 0.05, 0.0, 0.25, 0.25])  # state 0: 9 to 1 to 0 inside it
    counts = np.zeros(5)
    for _ in range(200):
        idx, _ = state_stratified_resample(w, states, rng, n=100)
        counts += np.bincount(idx, minlength=5)
    share = counts / counts.sum()
    assert share[2] == 0.0  # a zero weight is never drawn
    np.testing.assert_allclose(share, w, atol=0.01)


def _numpy_state_stratified(weights, states, rng, n):
    """The numpy expressions the compiled pass replaced (the reference it is held to, bit for bit)."""
    order = np.argsort(states, kind="stable")
    s_sorted = states[order]
    w_sorted = weights[order] / weights.sum()
    _, starts, sizes = np.unique(s_sorted, return_index=True, return_counts=True)
    mass = np.add.reduceat(w_sorted, starts)
    u = rng.random()
    alloc = np.maximum(np.diff(np.floor(np.concatenate([[0.0], np.cumsum(mass)]) * n + u)).astype(np.int64), 0)
    keep = alloc > 0
    mass, starts, sizes, alloc = mass[keep], starts[keep], sizes[keep], alloc[keep]
    gid = np.repeat(np.arange(len(alloc)), alloc)
    j = np.arange(int(alloc.sum())) - np.repeat(np.cumsum(alloc) - alloc, alloc)
    cum = np.cumsum(w_sorted)
    pos = np.concatenate([[0.0], cum])[starts][gid] + (j + rng.random()) / alloc[gid] * mass[gid]
    idx = np.clip(np.searchsorted(cum, pos, side="right"), starts[gid], starts[gid] + sizes[gid] - 1)
    new_w = mass[gid] / alloc[gid]
    return order[idx], new_w / new_w.sum()


@pytest.mark.parametrize("case", range(60))
def test_state_stratified_is_the_numpy_expressions_bit_for_bit(case):
    """Sizes from 1 to 6000 (numpy's pairwise sums change shape at 8 and 128), up to 40 states and state -1,
    weights skewed, half zero, unnormalised; resampled to the same or another size."""
    rng = np.random.default_rng(case)
    m, k = int(rng.integers(1, 6000)), int(rng.integers(1, 40))
    states = rng.integers(-1, k, m)
    weights = rng.random(m) ** rng.uniform(0.5, 8.0) * rng.uniform(0.1, 10.0)
    if case % 3 == 0:
        weights[rng.random(m) < 0.5] = 0.0
        weights[0] = 1.0
    n = m if case % 2 else int(rng.integers(1, 8000))
    keep, new_w = state_stratified_resample(weights, states, np.random.default_rng(case), n)
    ref_keep, ref_w = _numpy_state_stratified(weights, states, np.random.default_rng(case), n)
    assert np.array_equal(keep, ref_keep) and np.array_equal(new_w, ref_w)


def test_state_stratified_of_no_particles_is_empty():
    keep, new_w = state_stratified_resample(np.zeros(0), np.zeros(0, np.int64), np.random.default_rng(0))
    assert keep.dtype == np.int64 and len(keep) == 0 and len(new_w) == 0


@pytest.mark.parametrize("case", range(40))
def test_systematic_is_the_numpy_search_bit_for_bit(case):
    """The compiled merge walk picks what ``np.searchsorted`` of the positions picked: sizes 1 to 6000, weights
    skewed, many zero (ties in the cumulative sum), unnormalised, to the same or another size."""
    rng = np.random.default_rng(case)
    m = int(rng.integers(1, 6000))
    weights = rng.random(m) ** rng.uniform(0.5, 8.0) * rng.uniform(0.1, 10.0)
    if case % 3 == 0:
        weights[rng.random(m) < 0.5] = 0.0
        weights[-1] = 0.0  # trailing zeros: the clip to the last index
        weights[0] = 1.0
    n = m if case % 2 else int(rng.integers(1, 8000))
    cumulative = np.cumsum(weights, dtype=float)
    positions = (np.random.default_rng(case).random() + np.arange(n)) * (cumulative[-1] / n)
    reference = np.minimum(np.searchsorted(cumulative, positions, side="right"), m - 1)
    assert np.array_equal(systematic_resample(weights, np.random.default_rng(case), n), reference)
