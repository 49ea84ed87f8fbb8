"""A kidnap-aware particle filter (Monte Carlo localisation) over (x, y, yaw).

- Motion: sample_motion_model_odometry; particles leaving free space lose their weight.
- Sightings: the ambiguous multi-sign likelihood of ``SightingModel``.
- Put-down: the belief becomes global. The first sighting after it is fused by
  importance sampling from a mixture proposal (Thrun et al., Mixture MCL): most
  particles are drawn from the poses the sighting implies for every sign with
  that payload, a defensive share from the current cloud, each weighted by
  prior x likelihood / proposal, so that all consistent hypotheses keep their
  correct mass instead of the ones a uniform cloud happened to hit. The prior
  of a proposed pose accounts for the odometry since the put-down: the pose is
  driven back along it (with motion noise) and loses its prior if that path
  leaves free space, as the exact filter's walls would have removed it.
- Unannounced kidnaps: augmented MCL (Probabilistic Robotics Table 8.3) with
  short/long-term likelihood averages w_fast / w_slow; injected particles come
  from the same sensor proposal (sensor resetting). On by default, unlike AMCL.
- Resampling: systematic, when ESS < resample_ess_fraction * N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import require
from .base import Estimator, EstimatorConfig, weighted_pose_stats
from .records import Belief, Sighting
from .resampling import RESAMPLERS, effective_sample_size, state_stratified_resample

MAX_HISTORY = 3000  # motion increments kept after a put-down for the first sighting's prior


@dataclass(frozen=True)
class ParticleFilterConfig:
    n_particles: int = 2000
    resample_ess_fraction: float = 0.5
    recovery_enabled: bool = True
    recovery_alpha_slow: float = 0.001  # AMCL's recommended values (AMCL ships recovery off: 0.0 / 0.0)
    recovery_alpha_fast: float = 0.1
    defensive_fraction: float = 0.1  # share of the put-down proposal drawn from the prior
    resampler: str = "state_stratified"  # or "systematic", "filterpy"

    def __post_init__(self):
        require("particle_filter", "n_particles", self.n_particles, self.n_particles >= 10, "must be >= 10")
        require("particle_filter", "resample_ess_fraction", self.resample_ess_fraction,
                0 < self.resample_ess_fraction <= 1, "must be in (0, 1]")
        require("particle_filter", "recovery_alpha_slow", self.recovery_alpha_slow,
                0 <= self.recovery_alpha_slow < self.recovery_alpha_fast <= 1,
                "need 0 <= alpha_slow < alpha_fast <= 1")
        require("particle_filter", "defensive_fraction", self.defensive_fraction,
                0 < self.defensive_fraction < 1, "must be in (0, 1)")
        require("particle_filter", "resampler", self.resampler,
                self.resampler in RESAMPLERS or self.resampler == "state_stratified",
                f"one of state_stratified, {', '.join(RESAMPLERS)}")


class ParticleFilter(Estimator):
    name = "pf"

    def __init__(self, model, rng, config: EstimatorConfig | None = None,
                 pf_config: ParticleFilterConfig | None = None):
        super().__init__(model, rng, config)
        self.pf = pf_config or ParticleFilterConfig()
        self._resample = RESAMPLERS.get(self.pf.resampler, RESAMPLERS["systematic"])
        self.n = self.pf.n_particles
        self.poses = np.zeros((self.n, 3))
        self.weights = np.full(self.n, 1.0 / self.n)
        self.w_slow = 0.0
        self.w_fast = 0.0
        self.injected = 0
        self._go_global(None)

    # -- global / gaussian priors ---------------------------------------------------------
    def _sample_prior(self, n: int, lift_pose: np.ndarray | None) -> np.ndarray:
        xy = self.map.free.sample(n, self.rng)
        m = self.config.kidnap_prior_mass if lift_pose is not None else 0.0
        if m > 0:
            near = self.rng.random(n) < m
            k = int(near.sum())
            cand = lift_pose[:2] + self.config.kidnap_prior_sigma_m * self.rng.standard_normal((k, 2))
            ok = self.map.free.contains(cand[:, 0], cand[:, 1])
            xy[np.nonzero(near)[0][ok]] = cand[ok]
        yaw = self.rng.uniform(-math.pi, math.pi, n)
        return np.column_stack([xy, yaw])

    def _go_global(self, lift_pose):
        self.poses = self._sample_prior(self.n, lift_pose)
        self.weights = np.full(self.n, 1.0 / self.n)
        self._global_prior = True
        self._global_lift = lift_pose
        self._history: list[tuple[float, float, float]] = []  # motion since the put-down
        self._survival = 1.0  # share of the put-down prior that odometry has not driven into walls
        self.w_slow = self.w_fast = 0.0

    def _set_gaussian(self, mean, cov):
        self.poses = self.rng.multivariate_normal(mean, cov, size=self.n, method="eigh")
        self.poses[:, 2] = (self.poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
        free = self.map.free.contains(self.poses[:, 0], self.poses[:, 1])
        self.weights = np.where(free, 1.0, 0.0) if free.any() else np.ones(self.n)
        self.weights /= self.weights.sum()
        self._global_prior = False
        self.w_slow = self.w_fast = 0.0

    # -- motion ----------------------------------------------------------------------------
    def _apply_motion(self, rot1, trans, rot2):
        from .models import sample_motion

        self.poses = sample_motion(self.poses, rot1, trans, rot2, self.config.motion, self.rng)
        if self._global_prior and len(self._history) < MAX_HISTORY:
            self._history.append((rot1, trans, rot2))
        free = self.map.free.contains(self.poses[:, 0], self.poses[:, 1])
        w = np.where(free, self.weights, 0.0)
        total = w.sum()
        if total <= 0:  # every particle hit a wall: we are lost, start over
            self._go_global(None)
            return
        if self._global_prior:
            self._survival *= total
        self.weights = w / total

    # -- sightings --------------------------------------------------------------------------
    def _apply_sighting(self, z: Sighting, idx: np.ndarray):
        if self._global_prior:
            self._fuse_first_sighting(z, idx)
            return
        lik = self.sensor.likelihood(self.poses, z, idx)
        w_avg = float(self.weights @ lik)
        w = self.weights * lik
        self.weights = w / w.sum()
        if self.pf.recovery_enabled:
            if self.w_slow == 0.0:
                self.w_slow = self.w_fast = w_avg
            else:
                self.w_slow += self.pf.recovery_alpha_slow * (w_avg - self.w_slow)
                self.w_fast += self.pf.recovery_alpha_fast * (w_avg - self.w_fast)
        if effective_sample_size(self.weights) < self.pf.resample_ess_fraction * self.n:
            self._resample_with_recovery(z, idx)

    def _fuse_first_sighting(self, z: Sighting, idx: np.ndarray):
        """Importance sampling from beta * prior + (1 - beta) * sensor proposal."""
        beta = self.pf.defensive_fraction
        n_prior = int(round(beta * self.n))
        from_cloud = self.poses[self.rng.permutation(self._resample(self.weights, self.rng))[:n_prior]]
        poses = np.concatenate([from_cloud, self.sensor.sample_poses(z, idx, self.n - n_prior, self.rng)])
        prior = self.prior_density(poses, self._global_lift) * self._survives_history(poses) / self._survival
        q = beta * prior + (1 - beta) * self.sensor.proposal_density(poses, z, idx)
        lik = self.sensor.likelihood(poses, z, idx)
        w = np.where(q > 0, prior * lik / np.maximum(q, 1e-300), 0.0)
        if w.sum() <= 0:
            return  # nothing consistent: keep the global belief
        self.poses = poses
        self.weights = w / w.sum()
        self._global_prior = False
        if effective_sample_size(self.weights) < self.pf.resample_ess_fraction * self.n:
            self._resample_with_recovery(None, idx)

    def _survives_history(self, poses: np.ndarray) -> np.ndarray:
        """1.0 where the pose, driven back along the odometry since the put-down, stays in free space."""
        alive = np.ones(len(poses), bool)
        p = poses.copy()
        cfg = self.config.motion
        for rot1, trans, rot2 in reversed(self._history):
            noise = self.rng.standard_normal((len(p), 3))
            r1 = rot1 + math.sqrt(cfg.alpha1 * rot1**2 + cfg.alpha2 * trans**2) * noise[:, 0]
            tr = trans + math.sqrt(cfg.alpha3 * trans**2 + cfg.alpha4 * (rot1**2 + rot2**2)) * noise[:, 1]
            r2 = rot2 + math.sqrt(cfg.alpha1 * rot2**2 + cfg.alpha2 * trans**2) * noise[:, 2]
            heading = p[:, 2] - r2
            p[:, 0] -= tr * np.cos(heading)
            p[:, 1] -= tr * np.sin(heading)
            p[:, 2] = heading - r1
            alive &= self.map.free.contains(p[:, 0], p[:, 1])
        return alive.astype(float)

    def _resample_with_recovery(self, z: Sighting | None, idx: np.ndarray):
        if self.pf.resampler == "state_stratified":
            states = self.map.state_index(self.poses[:, 0], self.poses[:, 1], self.poses[:, 2])
            keep, new_w = state_stratified_resample(self.weights, states, self.rng)
        else:
            keep, new_w = self._resample(self.weights, self.rng), None
        self.poses = self.poses[keep]
        self.n = len(self.poses)
        self.weights = np.full(self.n, 1.0 / self.n) if new_w is None else new_w
        if z is None or not self.pf.recovery_enabled or self.w_slow <= 0:
            return
        p_inject = max(0.0, 1.0 - self.w_fast / self.w_slow)
        k = int(self.rng.binomial(self.n, p_inject)) if p_inject > 0 else 0
        if k == 0:
            return
        fresh = self.sensor.sample_poses(z, idx, k, self.rng)
        ok = self.map.free.contains(fresh[:, 0], fresh[:, 1])
        fresh = fresh[ok]
        if len(fresh):
            slots = self.rng.choice(self.n, len(fresh), replace=False)
            self.poses[slots] = fresh
            self.injected += len(fresh)

    # -- belief ------------------------------------------------------------------------------
    def _distribution(self, s: np.ndarray) -> np.ndarray:
        ok = s >= 0
        dist = np.bincount(s[ok], weights=self.weights[ok], minlength=self.map.n_states)
        total = dist.sum()
        return dist / total if total > 0 else np.full(self.map.n_states, 1.0 / self.map.n_states)

    def belief(self) -> Belief:
        s = self.map.state_index(self.poses[:, 0], self.poses[:, 1], self.poses[:, 2])
        dist = self._distribution(s)
        best = int(np.argmax(dist))
        sel = s == best
        if sel.sum() >= 2 and self.weights[sel].sum() > 0:
            mean, cov = weighted_pose_stats(self.poses[sel], self.weights[sel])
        else:
            mean, cov = weighted_pose_stats(self.poses, self.weights + 1e-300)
        return self._belief_from(dist, mean, cov, effective_sample_size(self.weights), self._global_prior)
