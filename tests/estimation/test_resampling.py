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
