"""A kidnap-aware particle filter (Monte Carlo localisation) over (x, y, yaw): the MCL core and its phases.

- Motion: ``motion.sample_motion``; particles leaving free space lose their weight.
- Sightings: the ambiguous multi-sign likelihood of ``likelihood.SightingModel``.
- Phases (``Phase``, one field the filter dispatches on): GLOBAL after a
  put-down (or at start), until the first sighting, which is fused by the
  mixture proposal of ``putdown``; SETTLING while that sighting's large cloud
  is kept for a few more sightings; TRACKING otherwise.
- Unannounced kidnaps: augmented MCL (Probabilistic Robotics Table 8.3) with
  short/long-term likelihood averages w_fast / w_slow; injected particles come
  from the same sensor proposal (sensor resetting). On by default, unlike AMCL.
- Resampling: state-stratified (each (node, heading) keeps its mass), when
  ESS < resample_ess_fraction * N, then per-mode kernel jitter (``modes``).
- Rival modes (twins that see the same thing): ``rivals.RivalTracker``.
- A sighting much sharper than the cloud is fused on a kernel-upsampled cloud
  (``refine_factor``), so that a mode's mass is not a guess from a handful of
  particles.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..config import require
from ..records import Belief, Sighting
from ..settings import Settings, param, section
from .base import Estimator, EstimatorConfig, weighted_pose_stats
from .modes import groups_of, jitter_modes, ranks_within, repeat_rows, take_rows
from .motion import draw_scales, sample_motion, standard_normal
from .putdown import PutDown, PutDownConfig, SettlingCloud, first_sighting_cloud, operator_cloud, sample_prior
from .recovery import AugmentedMCL
from .resampling import RESAMPLERS, effective_sample_size, state_stratified_resample
from .rivals import RivalConfig, RivalTracker

MIN_INJECTION = 0.01  # resample (and inject) whenever augmented MCL asks for more than this share
RESAMPLER_NAMES = ("state_stratified", *RESAMPLERS)


@dataclass(frozen=True)
class ParticleFilterConfig(Settings):
    n_particles: int = param(2000, "particles while tracking", lo=10)
    resample_ess_fraction: float = param(0.5, "resample when the effective sample size falls below this share",
                                         lo=0.0, hi=1.0, lo_open=True)
    recovery_enabled: bool = param(True, "augmented MCL: inject sensor-proposal particles when sightings surprise")
    recovery_alpha_slow: float = param(0.001, "augmented MCL's long-term average rate (AMCL's value)", lo=0.0,
                                       hi=1.0)
    recovery_alpha_fast: float = param(0.1, "augmented MCL's short-term average rate", lo=0.0, hi=1.0)
    recovery_ratio: float = param(0.2, "inject only once w_fast falls below this share of w_slow", lo=0.0, hi=1.0,
                                  lo_open=True)
    resampler: str = param("state_stratified", "resampling scheme", choices=RESAMPLER_NAMES)
    regularise: bool = param(True, "kernel jitter after resampling (regularised PF)")
    refine_factor: int = param(8, "kernel upsampling for a sighting much sharper than the cloud (1: off)", lo=1)
    refine_ess_fraction: float = param(0.1, "... when the update would leave the ESS below this share of N",
                                       lo=0.0, hi=1.0)
    put_down: PutDownConfig = section(PutDownConfig, "the first sighting after a put-down")
    rivals: RivalConfig = section(RivalConfig, "rival modes' quasi-Monte Carlo moments and tracking")

    def check(self):
        require("particle_filter", "recovery_alpha_slow", self.recovery_alpha_slow,
                self.recovery_alpha_slow < self.recovery_alpha_fast, "need alpha_slow < alpha_fast")


class Phase(enum.Enum):
    GLOBAL = "global"  # uniform over free space: after a put-down or at start, until the first sighting
    SETTLING = "settling"  # the first sighting's large proposal cloud, until it comes down to n_particles
    TRACKING = "tracking"  # n_particles, Monte Carlo localisation


class ParticleFilter(Estimator):
    name = "pf"

    def __init__(self, model, rng, config: EstimatorConfig | None = None,
                 pf_config: ParticleFilterConfig | None = None):
        super().__init__(model, rng, config)
        self.pf = pf_config or ParticleFilterConfig()
        self._resample = RESAMPLERS.get(self.pf.resampler, RESAMPLERS["systematic"])
        self.rivals = RivalTracker(self.pf.rivals, self.sensor, model.free, self.config.motion, model.n_states)
        self.poses = np.zeros((self.pf.n_particles, 3))
        self.weights = np.full(self.n, 1.0 / self.n)
        self.recovery = AugmentedMCL(self.pf.recovery_enabled, self.pf.recovery_alpha_slow,
                                     self.pf.recovery_alpha_fast, self.pf.recovery_ratio)
        self.injected = 0
        self.scales: np.ndarray | None = None  # (N, 2) per-particle odometry scale errors (distance, turn), if modelled
        self._ranks: np.ndarray | None = None  # common random numbers per particle (None: independent draws)
        self._moved = 0.0  # metres + radians since the scales were last resampled
        self.phase = Phase.GLOBAL
        self.put_down: PutDown | None = None  # while GLOBAL
        self.settling: SettlingCloud | None = None  # while SETTLING
        self._go_global(None)

    @property
    def n(self) -> int:
        """Particles now: n_particles, or more while a put-down's cloud settles."""
        return len(self._poses)

    @property
    def poses(self) -> np.ndarray:
        """(N, 3) particle poses (x, y, yaw) in the map frame, stored column-major."""
        return self._poses

    @poses.setter
    def poses(self, value: np.ndarray) -> None:
        # column-major: every hot-path operation reads a whole column (x, y or yaw); contiguous columns make
        # those ~10 us cheaper per full update than rows of three
        self._poses = np.asfortranarray(value, dtype=float)

    @property
    def strata(self) -> np.ndarray | None:
        """Common random numbers for the motion noise: the settling cloud's strata, else ranks within modes."""
        if self.settling is not None and self.settling.strata is not None:
            return self.settling.strata
        return self._ranks

    def _rank_by_state(self) -> None:
        """Ranks within (node, heading) states from now on (``modes.ranks_within``)."""
        states = self.map.state_index(self.poses[:, 0], self.poses[:, 1], self.poses[:, 2])
        self._ranks = ranks_within(groups_of(states, self.map.n_states))

    def set_particles(self, poses: np.ndarray, weights: np.ndarray) -> None:
        """Replace the cloud (tests and tools build beliefs by hand): a tracked belief with these particles."""
        self.poses = poses
        self.weights = np.asarray(weights, float) / np.sum(weights)
        self.scales = draw_scales(self.config.motion, self.n, self.rng)
        self._enter(Phase.TRACKING)
        self._rank_by_state()
        self.version += 1

    def _enter(self, phase: Phase) -> None:
        """Switch phase: each phase's state exists only in it; tracked rivals never outlive a phase change."""
        self.phase = phase
        if phase != Phase.GLOBAL:
            self.put_down = None
        if phase != Phase.SETTLING:
            self.settling = None
        self.rivals.reset()

    # -- global / gaussian priors ---------------------------------------------------------
    def _sample_prior(self, n: int, lift_pose: np.ndarray | None) -> np.ndarray:
        return sample_prior(self.map.free, n, lift_pose, self.config.kidnap_prior_mass,
                            self.config.kidnap_prior_sigma_m, self.rng)

    def _scale_population(self, n: int) -> np.ndarray | None:
        """n odometry scale errors for new particles: drawn from what the cloud has learnt (a kidnap does not
        change the wheels), or from the prior at first."""
        if self.scales is None:
            return draw_scales(self.config.motion, n, self.rng)
        return self.scales[self.rng.integers(0, len(self.scales), n)]

    def _go_global(self, lift_pose):
        self._enter(Phase.GLOBAL)
        self.put_down = PutDown(lift_pose)
        self.poses = self._sample_prior(self.pf.n_particles, lift_pose)
        self.weights = np.full(self.n, 1.0 / self.n)
        self.scales = self._scale_population(self.n)
        self.recovery.reset()
        self._ranks = None

    @property
    def is_global(self) -> bool:
        return self.phase == Phase.GLOBAL

    def _set_gaussian(self, mean, cov):
        self._enter(Phase.TRACKING)
        self.poses, self.weights = operator_cloud(mean, cov, self.pf.n_particles, self.config.operator_pose_doubt,
                                                  self.map.free, self._sample_prior, self.rng)
        self.scales = self._scale_population(self.n)
        self.recovery.reset()
        self._ranks = None

    # -- motion ----------------------------------------------------------------------------
    def _apply_motion(self, rot1, trans, rot2):
        self.poses = sample_motion(self.poses, rot1, trans, rot2, self.config.motion, self.rng, self.strata,
                                   self.scales)
        if self.scales is not None:
            self._moved += abs(trans) + abs(rot1) + abs(rot2)
        self.rivals.predict(rot1, trans, rot2)
        if self.phase == Phase.GLOBAL:
            self.put_down.record(rot1, trans, rot2)
        x, y = self.poses[:, 0], self.poses[:, 1]
        if not self.map.free.contains_all(x, y):  # (the common case, a cloud inside a corridor: the weights stand)
            free = self.map.free.contains(x, y)
            self.rivals.cut_by(~free, self.weights)
            w = np.where(free, self.weights, 0.0)
            total = w.sum()
            if total <= 0:  # every particle hit a wall: we are lost, start over
                self._go_global(None)
                return
            if self.phase == Phase.GLOBAL:
                self.put_down.survival *= total
            self.weights = w / total
        if self.phase == Phase.SETTLING:
            self.settling.moves_left -= 1
            if self.settling.moves_left <= 0:  # the sharp sightings did not come soon: not worth the large cloud
                self._enter(Phase.TRACKING)
                self._resample_with_recovery(None, np.zeros(0, np.int64))

    # -- sightings --------------------------------------------------------------------------
    def _apply_sighting(self, z: Sighting, idx: np.ndarray):
        if self.phase == Phase.GLOBAL:
            self._fuse_first_sighting(z, idx)
            return
        w = self._weights_after(z, idx)
        total = float(w.sum())  # = weights @ likelihood: the weights sum to 1
        self._evidence = total
        w_avg = total / self.sensor.peak_density(z) if self.pf.recovery_enabled else 0.0  # scale-free
        ess = total * total / float(w @ w)
        settling = self.phase == Phase.SETTLING
        if not settling and self.pf.refine_factor > 1 and ess < self.pf.refine_ess_fraction * self.n:
            self.rivals.reset()  # (a sighting this sharp is one the Gaussians do not resolve either)
            self._refined_update(z, idx, w_avg)  # (a settling cloud is already dense enough)
            return
        # Rival moments where the sighting tells the modes something (it cuts the ESS): a sighting that
        # leaves the weights nearly as they were cannot move a mode's mean by much chance either. Not while
        # a put-down cloud settles: its modes are the arcs a first sighting leaves, whose posterior a Gaussian
        # gets wrong (measured with 20000 particles: TV median 0.013 with them there, 0.005 without).
        found = None
        if not settling and self.rivals.wants(ess * float(self.weights @ self.weights)):
            found = self.rivals.posteriors(self.poses, self.weights, z, idx, self.rng)
        prior, self.weights = self.weights, w / total
        self.rivals.reset()
        if found is not None:
            self.weights = self.rivals.take(found, self.poses, self.weights, prior, total)
        self.recovery.observe(w_avg)
        if settling:  # still the put-down's large cloud: come down to n once settled, or once its
            self.settling.sightings_left -= 1  # effective size has fallen to what n particles would resample at
            if self.settling.sightings_left == 0:
                self._enter(Phase.TRACKING)
                self._resample_with_recovery(z, idx)
            elif ess < self.pf.resample_ess_fraction * self.pf.n_particles:
                self._resample_with_recovery(z, idx)
        elif ess < self.pf.resample_ess_fraction * self.n or self.recovery.injection_probability() > MIN_INJECTION:
            self._resample_with_recovery(z, idx)

    def _apply_unseen(self, window) -> None:
        """Negative information: the particles that should have read a sign lose weight; resample if needed.

        While global, the silence also goes into the put-down's history, so that
        the first sighting's proposals are weighed by it as the cloud was.
        """
        lf = self.unseen.log_factor(self.poses, window)
        if not lf.any():
            if self.phase == Phase.GLOBAL:
                self.put_down.record_unseen(window, 1.0)
            return
        w = self.weights * np.exp(lf)
        total = float(w.sum())
        if total <= 0.0:  # (exp of a finite log factor is positive: only an empty cloud gets here)
            return
        if self.phase == Phase.GLOBAL:
            self.weights = w / total
            self.rivals.reset()
            self.put_down.record_unseen(window, total)
            return
        self._take_weights(w / total)

    def _apply_scan(self, scan) -> None:
        """The scan's fit to the walls at each particle (``scan_model``); a scan proposes nothing (augmented MCL
        is left to the sightings). Its factors are positive and bounded: the weights keep a positive sum."""
        ll = self.scan_model.log_likelihood(self.poses, scan)
        w = self.weights * np.exp(ll - ll.max())
        self._take_weights(w / w.sum())

    def _take_weights(self, weights: np.ndarray) -> None:
        """Weights from evidence that moved no particle (silence, a scan); resample when the ESS asks."""
        self.weights = weights
        self.rivals.reset()
        limit = self.pf.n_particles if self.phase == Phase.SETTLING else self.n
        if effective_sample_size(self.weights) < self.pf.resample_ess_fraction * limit:
            self._resample_with_recovery(None, np.zeros(0, np.int64))

    def _refined_update(self, z: Sighting, idx: np.ndarray, w_avg: float) -> None:
        """A sighting much sharper than the cloud: fuse it on a kernel-upsampled cloud, then resample.

        With few particles where the likelihood is, a mode's mass factor is a
        Poisson-like guess that later sightings cannot undo; evaluating it on
        refine_factor jittered copies of each particle (the regularised PF's
        kernel density of the prior) cuts that variance, and state-stratified
        resampling brings the count back to n with every mode's mass kept.
        """
        k = self.pf.refine_factor
        old_poses, old_w = self.poses, self.weights
        self.poses = repeat_rows(old_poses, k)
        self.weights = np.repeat(old_w, k) / k
        if self.scales is not None:
            self.scales = np.repeat(self.scales, k, axis=0)
        states = self.map.state_index(old_poses[:, 0], old_poses[:, 1], old_poses[:, 2])
        new_states = np.repeat(states, k)
        jitter_modes(self.poses, self.weights, old_poses, old_w, states, new_states, self.map.n_states,
                     len(old_poses), self.map.free, self.rng, ranks_within(groups_of(new_states, self.map.n_states)))
        w = self._weights_after(z, idx)
        self.weights = w / w.sum()
        self.recovery.observe(w_avg)
        self._resample_with_recovery(z, idx)

    def _weights_after(self, z: Sighting, idx: np.ndarray) -> np.ndarray:
        """Unnormalised posterior weights of a sighting."""
        return self.weights * self.sensor.likelihood(self.poses, z, idx)

    def _fuse_first_sighting(self, z: Sighting, idx: np.ndarray):
        """The first sighting after a put-down, by the mixture proposal; then the cloud settles."""
        found = first_sighting_cloud(z, idx, self.poses, self.weights, self.put_down, self.pf.put_down,
                                     self.pf.n_particles, self.sensor, self.config.motion, self.map.free,
                                     self.prior_density, self._resample, self.rng, self.unseen)
        if found is None:
            return  # nothing consistent: keep the global belief
        self.poses, self.weights, strata = found
        population = self._scale_population(int(strata.max()) + 1)  # one per stratum: twin clouds stay congruent
        self.scales = None if population is None else population[strata]
        cfg = self.pf.put_down
        if cfg.settle_sightings == 0:
            self._enter(Phase.TRACKING)
            self._resample_with_recovery(None, idx)  # down to n, every mode keeping its mass
            return
        self._enter(Phase.SETTLING)
        self.settling = SettlingCloud(cfg.settle_sightings, cfg.settle_motion_steps, strata)

    def resample(self) -> None:
        """Resample now (state-stratified or as configured), with the kernel and rival moments as a sighting would."""
        self._resample_with_recovery(None, np.zeros(0, np.int64))

    def _resample_with_recovery(self, z: Sighting | None, idx: np.ndarray):
        states = self.map.state_index(self.poses[:, 0], self.poses[:, 1], self.poses[:, 2])
        size = len(self.poses) if self.phase == Phase.SETTLING else self.pf.n_particles
        if self.pf.resampler == "state_stratified":
            keep, new_w = state_stratified_resample(self.weights, states, self.rng, size)
        else:
            keep, new_w = self._resample(self.weights, self.rng, size), None
        if self.settling is not None:
            self.settling.strata = None
        old_poses, old_w = self.poses, self.weights
        self.poses = take_rows(self.poses, keep)
        self.weights = np.full(self.n, 1.0 / self.n) if new_w is None else new_w
        self._ranks = ranks_within(groups_of(states[keep], self.map.n_states))
        if self.scales is not None:  # the scales follow their particles, with a random walk to keep up
            walk = self.config.motion.scale_walk * np.sqrt(self._moved)
            draws = standard_normal(self.rng, 2, int(self._ranks.max()) + 1)  # (Box-Muller: a fifth of the ziggurat)
            steps = np.take(draws, self._ranks, axis=1).T.astype(float)
            self.scales = np.take(self.scales, keep, axis=0) + walk * steps
            self._moved = 0.0
        self.rivals.reindex(keep)
        if self.pf.regularise:
            # Regularised PF (Musso et al. 2001): resampling duplicates the particles that happened
            # to fit; kernel jitter per mode lets a cloud move off its ancestors.
            jitter_modes(self.poses, self.weights, old_poses, old_w, states, states[keep], self.map.n_states, None,
                         self.map.free, self.rng, self._ranks)
        if z is not None:
            self.injected += self.recovery.inject(self, z, idx)

    # -- belief ------------------------------------------------------------------------------
    def weighted_poses(self) -> tuple[np.ndarray, np.ndarray]:
        return self.poses, self.weights

    def belief(self) -> Belief:
        p, w = self.poses, self.weights
        states, mass = self.map.state_masses(p[:, 0], p[:, 1], p[:, 2], w)
        dist = normalised_masses(mass)
        best = int(np.argmax(dist))
        mean, cov, count = kernels.state_pose_moments(p[:, 0], p[:, 1], p[:, 2], w, states, best)
        if count < 2 or not mass[best] > 0:  # no estimate in the best state: the whole cloud's
            mean, cov = weighted_pose_stats(p, w + 1e-300)
        return self._belief_from(dist, mean, cov, effective_sample_size(w), self.phase == Phase.GLOBAL)


def normalised_masses(mass: np.ndarray) -> np.ndarray:
    """The belief over (node, heading) states from the weights summed per state (``MapModel.state_masses``):
    normalised; uniform when nothing is left."""
    total = mass.sum()
    return mass / total if total > 0 else np.full(len(mass), 1.0 / len(mass))
