"""Randomised quasi-Monte Carlo points: evenly spread draws for the estimates that decide a mode's mass.

A particle filter on an ambiguous map decides how much each twin mode is
worth from a few hundred particles per mode; i.i.d. draws leave each mode's
cloud (and so its mean and spread) off by ~1/sqrt(n), and every later sighting
turns that offset into mass for one twin and against the others. Points of a
low-discrepancy sequence fill the same distribution with errors closer to 1/n.
Here: the Sobol sequence in up to three dimensions (Joe and Kuo's direction
numbers; the same points as ``scipy.stats.qmc.Sobol(d, scramble=False)``, a
test checks it, without importing scipy.stats, which costs ~0.7 s), with a
random digital shift (XOR of each coordinate's bits with a random word) drawn
from the caller's ``numpy.random.Generator``: every point is uniform, so the
estimates are unbiased, and a seed reproduces them.
"""

from __future__ import annotations

import functools

import numpy as np

BITS = 32
MAX_DIMENSIONS = 3


@functools.lru_cache(maxsize=1)
def _direction_numbers() -> np.ndarray:
    """(3, 32) direction numbers v_k = m_k 2^(32 - k): primitive polynomials 1, x + 1, x^2 + x + 1."""
    m = np.ones((MAX_DIMENSIONS, BITS), np.uint64)
    m[2, 1] = 3  # Joe-Kuo: dimension 3 starts m = 1, 3
    for k in range(1, BITS):
        m[1, k] = (m[1, k - 1] << np.uint64(1)) ^ m[1, k - 1]  # s = 1: m_k = 2 m_(k-1) xor m_(k-1)
        if k >= 2:  # s = 2, a = 1: m_k = 2 m_(k-1) xor 4 m_(k-2) xor m_(k-2)
            m[2, k] = (m[2, k - 1] << np.uint64(1)) ^ (m[2, k - 2] << np.uint64(2)) ^ m[2, k - 2]
    shifts = np.uint64(BITS) - np.arange(1, BITS + 1, dtype=np.uint64)
    return m << shifts[None, :]


@functools.lru_cache(maxsize=16)
def _sobol_words(n: int, d: int) -> np.ndarray:
    """(n, d) unshifted Sobol points as 32-bit words (point i is the XOR of v_k over the set bits k of i)."""
    if not 1 <= d <= MAX_DIMENSIONS:
        raise ValueError(f"quasi_random: dimension {d} not in 1..{MAX_DIMENSIONS}")
    if not 1 <= n < 2**BITS:
        raise ValueError(f"quasi_random: {n} points not in 1..2^{BITS}")
    i = np.arange(n, dtype=np.uint64)
    words = np.zeros((n, d), np.uint64)
    v = _direction_numbers()[:d]
    for k in range(max(1, int(n - 1).bit_length())):
        bit = ((i >> np.uint64(k)) & np.uint64(1)).astype(bool)
        words[bit] ^= v[:, k]
    words.flags.writeable = False
    return words


def _shifted_unit(words: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """Sobol words XOR a digital shift, as numbers in (0, 1) (cell centres: ndtri stays finite)."""
    return ((words ^ shifts) + 0.5) * (1.0 / 2**BITS)


def uniform_points(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """(n, d) points in [0, 1)^d: the first n Sobol points with a random digital shift."""
    return _shifted_unit(_sobol_words(n, d), rng.integers(0, 2**BITS, d, dtype=np.uint64))


def normal_from_uniform(u: np.ndarray) -> np.ndarray:
    """Standard normal values of uniform ones (the inverse normal CDF)."""
    from scipy.special import ndtri  # scipy.special: a slow import only put-downs and rival modes need

    return ndtri(u)


def normal_points(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """(n, d) standard normal points: ``uniform_points`` through the inverse normal CDF."""
    return normal_from_uniform(uniform_points(n, d, rng))


def grouped_uniform_points(n: int, d: int, groups: int, rng: np.random.Generator,
                           common: bool = False) -> np.ndarray:
    """(n, d) points in [0, 1)^d; the rows i = g, g + groups, g + 2 groups, ... form one evenly spread set.

    For stratified draws that give row i to group i % groups: the same Sobol
    points for each group, so every group is evenly spread on its own; each
    group with its own digital shift, or with ``common`` one shift for all (row
    i then equals row i + groups ... of every other group: common random numbers).
    """
    rows = np.arange(n)
    words = _sobol_words(-(-n // groups), d)[rows // groups]
    shifts = rng.integers(0, 2**BITS, (1 if common else groups, d), dtype=np.uint64)
    return _shifted_unit(words, shifts[0] if common else shifts[rows % groups])
