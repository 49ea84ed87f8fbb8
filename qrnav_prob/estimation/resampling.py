"""Resamplers. Ours is vectorised and tolerant of weights that do not sum to exactly 1.

filterpy's systematic and stratified resamplers raise IndexError when the
cumulative sum of the weights ends below 1 (float round-off), and its residual
resampler is biased against particles of weight below 1/N, exactly the fresh
ones injected after a kidnap; ``filterpy_systematic`` guards the first defect.
"""

from __future__ import annotations

import numpy as np


def systematic_resample(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Low-variance resampling (Probabilistic Robotics Table 4.4): n indices (default len(weights)), one draw."""
    n = len(weights) if n is None else n
    cumulative = np.cumsum(weights, dtype=float)
    total = cumulative[-1]
    if not np.isfinite(total) or total <= 0:
        raise ValueError("weights must be finite with a positive sum")
    positions = (rng.random() + np.arange(n)) * (total / n)
    idx = np.searchsorted(cumulative, positions, side="right")
    return np.minimum(idx, len(weights) - 1)


def filterpy_systematic(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """filterpy's systematic_resample, guarded: normalised first, and its IndexError caught.

    filterpy draws from numpy's global random state; we seed it from ``rng`` so that
    runs stay reproducible.
    """
    from filterpy.monte_carlo import systematic_resample as fp_systematic  # filterpy: only this resampler

    w = np.asarray(weights, float)
    w = w / w.sum()
    if n is not None and n != len(w):  # filterpy only resamples to the same size
        return systematic_resample(w, rng, n)
    np.random.seed(int(rng.integers(0, 2**31 - 1)))  # noqa: NPY002 (filterpy uses the global state)
    try:
        return np.asarray(fp_systematic(w))
    except IndexError:  # cumsum ended a hair below 1.0
        return systematic_resample(w, rng)


RESAMPLERS = {"systematic": systematic_resample, "filterpy": filterpy_systematic}


def effective_sample_size(weights: np.ndarray) -> float:
    w = weights / weights.sum()
    return float(1.0 / np.sum(w * w))


def state_stratified_resample(weights: np.ndarray, states: np.ndarray, rng: np.random.Generator,
                              n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Systematic resampling within each (node, heading) state, keeping each state's mass exactly.

    Plain resampling re-estimates every mode's mass from particle counts and so
    lets equally likely modes drift apart by chance (the classic failure of a
    PF on an ambiguous map). Here particles are allotted to states
    systematically by mass, resampled systematically inside their state, and
    weighted so that the states' masses are what they were before.
    Returns (n indices, new weights); n defaults to len(weights).
    """
    n = len(weights) if n is None else n
    order = np.argsort(states, kind="stable")
    s_sorted = states[order]
    w_sorted = weights[order] / weights.sum()
    _, starts, sizes = np.unique(s_sorted, return_index=True, return_counts=True)
    mass = np.add.reduceat(w_sorted, starts)
    u = rng.random()
    alloc = np.diff(np.floor(np.concatenate([[0.0], np.cumsum(mass)]) * n + u)).astype(np.int64)
    alloc = np.maximum(alloc, 0)
    keep = alloc > 0
    mass, starts, sizes, alloc = mass[keep], starts[keep], sizes[keep], alloc[keep]
    total = int(alloc.sum())
    gid = np.repeat(np.arange(len(alloc)), alloc)
    j = np.arange(total) - np.repeat(np.cumsum(alloc) - alloc, alloc)
    cum = np.cumsum(w_sorted)
    before = np.concatenate([[0.0], cum])[starts]
    pos = before[gid] + (j + rng.random()) / alloc[gid] * mass[gid]
    idx = np.searchsorted(cum, pos, side="right")
    idx = np.clip(idx, starts[gid], starts[gid] + sizes[gid] - 1)
    new_w = mass[gid] / alloc[gid]
    new_w /= new_w.sum()
    return order[idx], new_w
