"""Randomised quasi-Monte Carlo points: uniform, seeded, and far more even than i.i.d. draws."""

from __future__ import annotations

import numpy as np
import pytest

from qrnav_prob.estimation.quasi_random import _sobol_words, grouped_uniform_points, normal_points, uniform_points


def _smooth(u: np.ndarray) -> np.ndarray:
    """A smooth test integrand on [0, 1)^3 with a known integral: prod (1 + sin(2 pi u_i) / 2 + u_i - 1/2) = 1."""
    return np.prod(1.0 + 0.5 * np.sin(2 * np.pi * u) + (u - 0.5), axis=1)


def test_points_are_in_the_unit_cube_and_seeded():
    a = uniform_points(300, 3, np.random.default_rng(5))
    assert a.shape == (300, 3) and (a >= 0).all() and (a < 1).all()
    assert np.array_equal(a, uniform_points(300, 3, np.random.default_rng(5)))
    assert not np.array_equal(a, uniform_points(300, 3, np.random.default_rng(6)))


def test_the_points_are_scipys_sobol_points():
    """The same 1024 points as scipy.stats.qmc's unscrambled Sobol sequence, which lists them in Gray-code order."""
    from scipy.stats import qmc

    i = np.arange(1024)
    ours = _sobol_words(1024, 3)[i ^ (i >> 1)] / 2.0**32
    assert np.array_equal(ours, qmc.Sobol(3, scramble=False).random_base2(10))


def test_integration_error_is_far_below_iid():
    """Unbiased (the random shift) and, at 512 points, an RMS error >= 10x below i.i.d. uniforms' (measured: 19x)."""
    qmc = np.array([_smooth(uniform_points(512, 3, np.random.default_rng(s))).mean() for s in range(200)])
    iid = np.array([_smooth(np.random.default_rng(s).random((512, 3))).mean() for s in range(200)])
    rms_qmc, rms_iid = np.sqrt(((qmc - 1) ** 2).mean()), np.sqrt(((iid - 1) ** 2).mean())
    assert abs(qmc.mean() - 1) < 3 * qmc.std() / np.sqrt(200) + 1e-12
    assert rms_qmc < 0.1 * rms_iid


def test_normal_points_have_the_moments_of_a_standard_normal():
    g = normal_points(512, 3, np.random.default_rng(1))
    # i.i.d.: the mean is off by ~1 / sqrt(512) = 0.044, the covariance by ~0.06
    assert np.abs(g.mean(0)).max() < 0.01
    assert np.cov(g.T) == pytest.approx(np.eye(3), abs=0.02)


@pytest.mark.parametrize("groups", [1, 3, 8])
def test_each_group_of_grouped_points_is_evenly_spread_on_its_own(groups):
    u = grouped_uniform_points(1000, 3, groups, np.random.default_rng(groups))
    assert u.shape == (1000, 3) and (u >= 0).all() and (u < 1).all()
    for g in range(groups):
        rows = u[g::groups]
        assert abs(_smooth(rows).mean() - 1) < 0.01 * (1 + groups / 4)  # i.i.d. at 125 points: ~0.05


def test_common_grouped_points_give_every_group_the_same_rows():
    """Common random numbers: row g + j * groups is one point for every group g, and still evenly spread."""
    u = grouped_uniform_points(1200, 3, 4, np.random.default_rng(5), common=True)
    assert all((u[g::4] == u[0::4]).all() for g in range(1, 4))
    assert abs(_smooth(u[0::4]).mean() - 1) < 0.02
    v = grouped_uniform_points(1200, 3, 4, np.random.default_rng(5))
    assert not (v[1::4] == v[0::4]).all()  # without: a shift per group
