"""After a put-down: the first sighting's mixture proposal (Mixture MCL) and the large cloud it leaves.

The belief is global after a put-down. The first sighting is fused by
importance sampling from beta * prior + (1 - beta) * sensor proposal (Thrun
et al., Mixture MCL): most draws come from the poses the sighting implies for
every sign with that payload, a defensive share from the current cloud, each
weighted by prior x likelihood / proposal, so that every consistent
hypothesis keeps its correct mass instead of the ones a uniform cloud
happened to hit. The prior of a proposed pose accounts for the odometry since
the put-down: the pose is driven back along it (with motion noise and a draw
of the wheels' systematic error) and loses its prior if that path leaves free
space, as the exact filter's walls would have removed it.

Those draws (first_sighting_oversample x n) stay the cloud for the next
settle_sightings sightings (at most settle_motion_steps odometry updates)
before coming down to n: the second sighting is the sharp one, and each of
~10 modes judged on its ~200 share of n particles would keep the chance bias
of that judgement for the rest of the drive. Until the cloud is first
resampled, draws of one quasi-random stratum share their motion noise
(common random numbers), so that twin signs' clouds stay congruent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..records import Sighting
from ..settings import Settings, param
from .motion import MotionModelConfig, survives_history

MAX_HISTORY = 3000  # motion increments kept after a put-down for the first sighting's prior


@dataclass(frozen=True)
class PutDownConfig(Settings):
    defensive_fraction: float = param(0.1, "share of the first sighting's proposal drawn from the prior", lo=0.0,
                                      hi=1.0, lo_open=True, hi_open=True)
    first_sighting_oversample: int = param(8, "proposal draws per particle for the first sighting after a put-down",
                                           lo=1)
    settle_sightings: int = param(4, "sightings after the first for which those draws are kept", lo=0)
    settle_motion_steps: int = param(100, "... and at most this many odometry updates (a turn after a look: ~60)",
                                     lo=1)


@dataclass
class PutDown:
    """The global belief after a put-down, until its first sighting: the lift pose and the odometry since."""

    lift_pose: np.ndarray | None
    history: list[tuple[float, float, float]] = field(default_factory=list)
    survival: float = 1.0  # share of the put-down prior that odometry has not driven into walls

    def record(self, rot1: float, trans: float, rot2: float) -> None:
        if len(self.history) < MAX_HISTORY:
            self.history.append((rot1, trans, rot2))

    def record_unseen(self, window, kept_share: float) -> None:
        """A negative-information window, and the share of the prior's mass its silence kept."""
        if len(self.history) < MAX_HISTORY:
            self.history.append(window)
            self.survival *= kept_share


@dataclass
class SettlingCloud:
    """The first sighting's large cloud while it settles."""

    sightings_left: int
    moves_left: int
    strata: np.ndarray | None  # common random numbers per particle, until the cloud is first resampled


def sample_prior(free, n: int, lift_pose: np.ndarray | None, near_mass: float, near_sigma_m: float,
                 rng: np.random.Generator) -> np.ndarray:
    """n poses from the put-down prior: uniform over free space and heading, ``near_mass`` of them near the
    lift (within ``near_sigma_m``) when the lift pose is known."""
    xy = free.sample(n, rng)
    m = near_mass if lift_pose is not None else 0.0
    if m > 0:
        near = rng.random(n) < m
        k = int(near.sum())
        cand = lift_pose[:2] + near_sigma_m * rng.standard_normal((k, 2))
        ok = free.contains(cand[:, 0], cand[:, 1])
        xy[np.nonzero(near)[0][ok]] = cand[ok]
    yaw = rng.uniform(-math.pi, math.pi, n)
    return np.column_stack([xy, yaw])


def operator_cloud(mean: np.ndarray, cov: np.ndarray, n: int, doubt: float, free, sample_prior,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(poses, normalised weights) for an operator's pose: n draws from its Gaussian, ``doubt`` of them from
    ``sample_prior(k, None)`` instead (the pose is evidence, not truth), those off free space at no weight."""
    poses = rng.multivariate_normal(mean, cov, size=n, method="eigh")
    k = int(round(doubt * n))
    if k:
        poses[:k] = sample_prior(k, None)
    poses[:, 2] = (poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
    inside = free.contains(poses[:, 0], poses[:, 1])
    weights = np.where(inside, 1.0, 0.0) if inside.any() else np.ones(n)
    return poses, weights / weights.sum()


def first_sighting_cloud(z: Sighting, idx: np.ndarray, poses: np.ndarray, weights: np.ndarray, put_down: PutDown,
                         cfg: PutDownConfig, n_particles: int, sensor, motion: MotionModelConfig, free, prior_density,
                         resample, rng: np.random.Generator, unseen=None):
    """(poses, normalised weights, strata) of the mixture-proposal cloud for the first sighting; None if nothing fits.

    ``prior_density(poses, lift_pose)`` is the put-down prior; ``resample``
    draws the defensive share from the current cloud; ``unseen`` weighs the
    proposals by the negative-information windows since the put-down.
    """
    beta = cfg.defensive_fraction
    draws = n_particles * cfg.first_sighting_oversample
    n_prior = int(round(beta * draws))
    cloud = resample(weights, rng)
    from_cloud = poses[cloud[rng.integers(0, len(cloud), n_prior)]]
    new = np.concatenate([from_cloud, sensor.sample_poses(z, idx, draws - n_prior, rng)])
    proposed = sensor.proposal_strata(draws - n_prior, idx)
    strata = np.concatenate([proposed[-1] + 1 + np.arange(n_prior), proposed])
    alive = survives_history(new, put_down.history, motion, free, rng, unseen)
    prior = prior_density(new, put_down.lift_pose) * alive / put_down.survival
    q = beta * prior + (1 - beta) * sensor.proposal_density(new, z, idx)
    lik = sensor.likelihood(new, z, idx)
    w = np.where(q > 0, prior * lik / np.maximum(q, 1e-300), 0.0)
    if w.sum() <= 0:
        return None
    return new, w / w.sum(), strata
