"""A particle cloud's modes: their moments, which are compact, and the kernel that keeps them movable.

A mode is the particles of one (node, heading) state (state -1, outside free
space, is one more group). Resampling duplicates the particles that happened
to fit; the regularised PF's kernel (Musso et al. 2001) jitters each compact
mode with its own covariance (Silverman's bandwidth), and when modes compete
each one is mapped back onto the mean and covariance it had, so that chance
in resampling does not decide which twin gains.
"""

from __future__ import annotations

import numpy as np

from .. import kernels
from ..angles import wrap
from .motion import standard_normal

MIN_MODE_PARTICLES = 20  # modes with fewer particles are not described by a Gaussian
COMPACT_STD_M = 0.5  # a mode this compact (position and heading std) gets its own kernel
COMPACT_STD_RAD = 0.25


def take_rows(poses: np.ndarray, index: np.ndarray) -> np.ndarray:
    """poses[index] for an (N, 3) pose array, column-major out (the filter's layout): numpy's take along rows
    of a column-major array copies it whole first (~15x the time for 16000 rows); along its (3, N) transpose
    it does not."""
    return np.take(poses.T, index, axis=1).T


def repeat_rows(poses: np.ndarray, k: int) -> np.ndarray:
    """np.repeat(poses, k, axis=0), column-major out (``take_rows``'s reason: ~20x less for 16000 rows)."""
    return np.repeat(poses.T, k, axis=1).T


def groups_of(states: np.ndarray, n_states: int) -> np.ndarray:
    """Mode index per particle: its (node, heading) state, and state -1 (outside free space) last."""
    return np.where(states >= 0, states, n_states)


def ranks_within(groups: np.ndarray) -> np.ndarray:
    """Each particle's rank among its group's, in array order: the key of the filter's common random numbers.

    Particles of equal rank in different modes draw the same noise, so twin
    modes that start congruent (the same shape, the same weights, as twin
    signs' clouds do) move, resample and jitter alike and stay congruent: a
    mode's share is then not decided by the chance in its own draws.
    """
    return kernels.ranks_within(np.ascontiguousarray(groups, np.int64))


def moments(poses, weights, groups, k) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(mass, count, mean (k, 3), covariance (k, 3, 3)) of each mode; yaw circular (float32 sin / cos for the
    circular mean, as in ``weighted_pose_stats``). Compiled: ``kernels.group_moments``."""
    t32 = poses[:, 2].astype(np.float32)
    return kernels.group_moments(np.ascontiguousarray(poses[:, 0]), np.ascontiguousarray(poses[:, 1]),
                                 np.ascontiguousarray(poses[:, 2]), np.sin(t32).astype(float),
                                 np.cos(t32).astype(float), np.ascontiguousarray(weights, float),
                                 np.ascontiguousarray(groups, np.int64), int(k))


def compact(count, cov) -> np.ndarray:
    """Modes with enough particles and a small spread: a Gaussian describes them."""
    return ((count >= MIN_MODE_PARTICLES) & (cov[:, 0, 0] <= COMPACT_STD_M**2)
            & (cov[:, 1, 1] <= COMPACT_STD_M**2) & (cov[:, 2, 2] <= COMPACT_STD_RAD**2))


def cholesky(cov: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of (k, 3, 3) pose covariances, each + 1e-10 I (``kernels.pose_choleskys``);
    numpy's LinAlgError for one that is not positive definite."""
    cov = np.ascontiguousarray(cov, float)
    factors, ok = kernels.pose_choleskys(cov, 1e-10)
    return factors if ok else np.linalg.cholesky(cov + 1e-10 * np.eye(3))


def jitter_modes(poses, weights, old_poses, old_w, old_states, new_states, n_states: int, bandwidth_n: int | None,
                 free, rng: np.random.Generator, ranks: np.ndarray | None = None) -> None:
    """Gaussian kernel jitter of ``poses`` (copies of old particles), per compact mode, in place.

    Silverman's bandwidth (d = 3) for each mode's count (or its share of
    ``bandwidth_n``); moves that would leave free space are not taken. With
    more than one compact mode, each mode's new particles then get back the
    mean and covariance the mode had before (``restore_moments``). ``ranks``:
    common random numbers (``ranks_within``) for the kernel's draws.
    """
    k = n_states + 1  # state -1 (outside free space) becomes the last group
    _, count, mean, cov = moments(old_poses, old_w, groups_of(old_states, n_states), k)
    is_compact = compact(count, cov)
    if not is_compact.any():
        return
    targets, c, columns, n_new = kernels.compact_targets(np.ascontiguousarray(new_states, np.int64), n_states,
                                                         is_compact, _NO_RANKS if ranks is None else ranks)
    n_eff = bandwidth_n * count / len(old_states) if bandwidth_n else n_new
    h = (4.0 / (np.maximum(n_eff, 1.0) * 5.0)) ** (1.0 / 7.0)
    chol = cholesky(cov)
    noise = standard_normal(rng, 3, len(targets) if ranks is None else int(ranks.max()) + 1)
    factors = chol * h[:, None, None]
    _affine_in_free(poses, targets, c, _OWN_POSES, factors, noise, columns, free)
    if np.count_nonzero(is_compact) > 1:  # one mode has no rival whose mass its chance shape could take
        restore_moments(poses, weights, targets, c, mean, chol, is_compact, k, free)


def restore_moments(poses, weights, targets, c, old_mean, old_chol, is_compact, k, free, current=None) -> None:
    """Give each compact mode's particles (``targets``, of modes ``c``) the mean and covariance it had, in place.

    Resampling moves a mode's sample mean by chance and the kernel widens it
    by (1 + h^2); left alone, that chance shape decides the mode's mass at
    every later sighting (the twin whose cloud happens to sit nearer the
    truth keeps gaining). An affine map per mode, x -> m + L_old L_new^-1 (x - m_new),
    keeps what the weighted cloud said and only the diversity of the jitter.
    ``current``: the modes' (k, 3) means and (k, 3, 3) covariances now, when the caller has them.
    """
    modes = np.nonzero(is_compact)[0]
    slot = np.full(k, -1)
    slot[modes] = np.arange(len(modes))
    j = slot[c]  # targets are exactly the particles of compact modes
    sub = take_rows(poses, targets)
    if current is None:
        _, _, mean, cov = moments(sub, weights[targets], j, len(modes))
    else:
        mean, cov = current[0][modes], current[1][modes]
    gain = old_chol[modes] @ np.linalg.inv(cholesky(cov))
    d = np.stack((sub[:, 0] - mean[j, 0], sub[:, 1] - mean[j, 1], wrap(sub[:, 2] - mean[j, 2])))
    _affine_in_free(poses, targets, j, np.ascontiguousarray(old_mean[modes]), gain, d, np.arange(len(targets)), free)


_OWN_POSES = np.zeros((0, 3))
_NO_RANKS = np.zeros(0, np.int64)  # (``kernels.compact_targets``: each target its own noise column)


def _affine_in_free(poses, targets, modes, offsets, factors, v, columns, free) -> None:
    """``kernels.affine_in_free`` on a free space's raster (one pass: the move, the free-space test, the wrap)."""
    kernels.affine_in_free(poses, targets, modes, offsets, factors, v, columns,
                           free.raster_flat, free.width, free.height, free.x_min, free.y_min, free.resolution)
