"""Resamplers. Ours is vectorised and tolerant of weights that do not sum to exactly 1.

filterpy's systematic and stratified resamplers raise IndexError when the
cumulative sum of the weights ends below 1 (float round-off), and its residual
resampler is biased against particles of weight below 1/N, exactly the fresh
ones injected after a kidnap; ``filterpy_systematic`` guards the first defect.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..kernels import pairwise_sum


def systematic_resample(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Low-variance resampling (Probabilistic Robotics Table 4.4): n indices (default len(weights)), one draw."""
    n = len(weights) if n is None else n
    cumulative = np.cumsum(weights, dtype=float)
    total = cumulative[-1]
    if not np.isfinite(total) or total <= 0:
        raise ValueError("weights must be finite with a positive sum")
    return _systematic(cumulative, rng.random(), n)


@numba.njit(cache=True)
def _systematic(cumulative, u, n):
    """``np.searchsorted(cumulative, (u + arange(n)) * (total / n), side="right")``, clipped to the last index,
    as one merge walk: the positions rise, so each search starts where the last one ended."""
    m = len(cumulative)
    step = cumulative[m - 1] / n
    out = np.empty(n, np.int64)
    k = 0
    for i in range(n):
        pos = (u + i) * step
        while k < m and cumulative[k] <= pos:
            k += 1
        out[i] = min(k, m - 1)
    return out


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
    Returns (n indices, new weights); n defaults to len(weights). One compiled
    pass (``_stratified``); the sums numpy would take pairwise are taken so.
    """
    n = len(weights) if n is None else n
    weights = np.ascontiguousarray(weights, float)
    if len(weights) == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    u, r = rng.random(), rng.random()  # (the allotment's offset, then the offset within every state)
    keep, new_w = _stratified(weights, np.ascontiguousarray(states, np.int64), float(weights.sum()), n, u, r)
    new_w /= new_w.sum()
    return keep, new_w


@numba.njit(cache=True)
def _stable_order(states):
    """``np.argsort(states, kind="stable")`` of small integers, by counting: equal states keep their order."""
    lo, hi = states.min(), states.max()
    counts = np.zeros(hi - lo + 2, np.int64)
    for i in range(len(states)):
        counts[states[i] - lo + 1] += 1
    for k in range(1, len(counts)):
        counts[k] += counts[k - 1]
    order = np.empty(len(states), np.int64)
    for i in range(len(states)):
        k = states[i] - lo
        order[counts[k]] = i
        counts[k] += 1
    return order


@numba.njit(cache=True)
def _stratified(weights, states, total, n, u, r):
    """``state_stratified_resample`` after its draws: a stable counting sort by state, the states' masses
    (``np.add.reduceat``: the first element plus the pairwise sum of the rest), the systematic allotment of n
    particles by mass, the systematic draws inside each state (a merge walk along the sorted weights'
    cumulative sum, clipped to the state), and the weights that keep each state's mass."""
    m = len(weights)
    order = _stable_order(states)
    w_sorted = np.empty(m)
    cum = np.empty(m)
    running = 0.0
    for i in range(m):
        w_sorted[i] = weights[order[i]] / total
        running += w_sorted[i]
        cum[i] = running
    starts = np.empty(m, np.int64)
    g = 0
    for i in range(m):
        if i == 0 or states[order[i]] != states[order[i - 1]]:
            starts[g] = i
            g += 1
    starts = starts[:g]
    ends = np.empty(g, np.int64)
    ends[:-1] = starts[1:]
    ends[-1] = m
    alloc = np.empty(g, np.int64)
    mass = np.empty(g)
    acc = 0.0
    prev = math.floor(0.0 * n + u)
    for k in range(g):
        mass[k] = w_sorted[starts[k]] + pairwise_sum(w_sorted, starts[k] + 1, ends[k] - starts[k] - 1)
        acc += mass[k]
        cur = math.floor(acc * n + u)
        alloc[k] = max(int(cur - prev), 0)
        prev = cur
    out_n = alloc.sum()
    keep = np.empty(out_n, np.int64)
    new_w = np.empty(out_n)
    o = 0
    for k in range(g):
        before = cum[starts[k] - 1] if starts[k] > 0 else 0.0
        a = starts[k]  # searchsorted(cum, pos, side="right") clipped to the state, as a merge walk: every
        last = ends[k] - 1  # cum before the state is <= before <= pos, and the positions rise with j
        for j in range(alloc[k]):
            pos = before + (j + r) / alloc[k] * mass[k]
            while a < last and cum[a] <= pos:
                a += 1
            keep[o] = order[a]
            new_w[o] = mass[k] / alloc[k]
            o += 1
    return keep, new_w
