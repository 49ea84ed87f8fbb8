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
  Those draws (first_sighting_oversample x n) stay the cloud for the next
  settle_sightings sightings and only then come down to n: the second sighting
  is the sharp one, and each of ~10 modes judged on its ~200 share of n
  particles keeps the chance bias of that judgement for the rest of the drive.
- Unannounced kidnaps: augmented MCL (Probabilistic Robotics Table 8.3) with
  short/long-term likelihood averages w_fast / w_slow; injected particles come
  from the same sensor proposal (sensor resetting). On by default, unlike AMCL.
- Resampling: state-stratified (each (node, heading) keeps its mass), when
  ESS < resample_ess_fraction * N, then per-mode kernel jitter (regularised PF);
  with rival modes, each compact mode's new particles get back the mean and
  covariance it had, so that chance in resampling does not pick the twin.
- Rival modes (twins that see the same thing): their posterior moments and,
  where it agrees with the particles, their mass factor from quasi-Monte Carlo
  on each mode's Gaussian, which the linearised motion model then carries to
  the next sighting; the put-down cloud uses common random numbers (the same
  points and motion noise for every sign's share). Chance in each mode's own
  draws would otherwise decide, over many sightings, which twin gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import require
from .base import Estimator, EstimatorConfig, survives_history, weighted_pose_stats
from .models import sample_motion, standard_normal, wrap
from .quasi_random import normal_points
from .records import Belief, Sighting
from .resampling import RESAMPLERS, effective_sample_size, state_stratified_resample

MAX_HISTORY = 3000  # motion increments kept after a put-down for the first sighting's prior
MIN_MODE_PARTICLES = 20  # modes with fewer particles keep the plain particle update
COMPACT_STD_M = 0.5  # a mode this compact (position and heading std) gets its own kernel
COMPACT_STD_RAD = 0.25
RIVAL_SPAN_M = 1.0  # modes closer than this are not rivals (twin signs stand metres apart)
RIVAL_AGREEMENT_CHI2 = 11.3  # chi-square, 3 dof, 1%: a Gaussian posterior mean farther from the particles' is refused
RIVAL_ESS_CUT = 0.9  # rival moments only for a sighting that cuts the ESS below this share of what it was
RIVAL_SPREAD_M = 0.3  # rivals need a cloud this spread (std in x or y): mass p at distance d gives d sqrt(p (1 - p))
EVIDENCE_AGREEMENT_SIGMA = 3.0  # a rival's Gaussian mass factor is taken within this many of its particles' errors
MIN_INJECTION = 0.01  # resample (and inject) whenever augmented MCL asks for more than this share


@dataclass(frozen=True)
class ParticleFilterConfig:
    n_particles: int = 2000
    resample_ess_fraction: float = 0.5
    recovery_enabled: bool = True
    recovery_alpha_slow: float = 0.001  # AMCL's recommended values (AMCL ships recovery off: 0.0 / 0.0)
    recovery_alpha_fast: float = 0.1
    recovery_ratio: float = 0.2  # inject only once w_fast falls below this share of w_slow
    defensive_fraction: float = 0.1  # share of the put-down proposal drawn from the prior
    resampler: str = "state_stratified"  # or "systematic", "filterpy"
    first_sighting_oversample: int = 8  # proposal draws per particle for the first sighting after a put-down
    settle_sightings: int = 4  # sightings after the first for which those draws are kept, before coming down to n
    settle_motion_steps: int = 100  # ... and at most this many odometry updates (update_min_d / _a each: ~10 m, 10 rad)
    regularise: bool = True  # kernel jitter after resampling (regularised PF)
    refine_factor: int = 8  # kernel upsampling for a sighting much sharper than the cloud (1: off)
    refine_ess_fraction: float = 0.1  # ... when the update would leave ESS below this share of N
    rival_moments: bool = True  # rival modes take their posterior mean / covariance from quasi-Monte Carlo
    rival_moment_points: int = 256  # ... points per mode (512: the same TV figures, 1.5x the cost)
    rival_tracking: bool = True  # while rivals compete: their masses from the same integral, moments through motion

    def __post_init__(self):
        require("particle_filter", "n_particles", self.n_particles, self.n_particles >= 10, "must be >= 10")
        require("particle_filter", "resample_ess_fraction", self.resample_ess_fraction,
                0 < self.resample_ess_fraction <= 1, "must be in (0, 1]")
        require("particle_filter", "recovery_alpha_slow", self.recovery_alpha_slow,
                0 <= self.recovery_alpha_slow < self.recovery_alpha_fast <= 1,
                "need 0 <= alpha_slow < alpha_fast <= 1")
        require("particle_filter", "recovery_ratio", self.recovery_ratio, 0 < self.recovery_ratio <= 1,
                "must be in (0, 1]")
        require("particle_filter", "settle_sightings", self.settle_sightings, self.settle_sightings >= 0,
                "must be >= 0")
        require("particle_filter", "settle_motion_steps", self.settle_motion_steps, self.settle_motion_steps >= 1,
                "must be >= 1")
        require("particle_filter", "rival_moment_points", self.rival_moment_points, self.rival_moment_points >= 64,
                "must be >= 64")
        require("particle_filter", "defensive_fraction", self.defensive_fraction,
                0 < self.defensive_fraction < 1, "must be in (0, 1)")
        require("particle_filter", "resampler", self.resampler,
                self.resampler in RESAMPLERS or self.resampler == "state_stratified",
                f"one of state_stratified, {', '.join(RESAMPLERS)}")


def _per_particle_affine(offset, matrices, mode, v, per_particle_offset: bool = False) -> list[np.ndarray]:
    """[offset + M v] per particle, axis by axis, with M = matrices[mode] (3 x 3) for each particle's mode.

    Nine gathered coefficients and multiply-adds over contiguous columns: several times cheaper than
    einsum over an (N, 3, 3) stack of gathered matrices. ``offset`` is (modes, 3), or (N, 3) per particle.
    """
    out = []
    for a in range(3):
        acc = offset[:, a].copy() if per_particle_offset else offset[mode, a]
        for b in range(3):
            coef = matrices[:, a, b]
            if coef.any():  # (Cholesky factors: the upper triangle is zero)
                acc += coef[mode] * v[b]
        out.append(acc)
    return out


class ParticleFilter(Estimator):
    name = "pf"

    def __init__(self, model, rng, config: EstimatorConfig | None = None,
                 pf_config: ParticleFilterConfig | None = None):
        super().__init__(model, rng, config)
        self.pf = pf_config or ParticleFilterConfig()
        self._resample = RESAMPLERS.get(self.pf.resampler, RESAMPLERS["systematic"])
        self.poses = np.zeros((self.pf.n_particles, 3))
        self.weights = np.full(self.n, 1.0 / self.n)
        self.w_slow = 0.0
        self.w_fast = 0.0
        self.injected = 0
        self._settle = 0  # sightings left before the put-down's large cloud comes down to n_particles
        self._settle_moves = 0  # ... and odometry updates left
        self._tracked = None  # (groups, k, which modes, means, covariances): the rival Gaussians the filter carries
        self._strata = None  # a put-down cloud's common random numbers, until it is first resampled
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
        self._settle = 0
        self._strata = None
        self._tracked = None
        self.poses = self._sample_prior(self.pf.n_particles, lift_pose)
        self.weights = np.full(self.n, 1.0 / self.n)
        self._global_prior = True
        self._global_lift = lift_pose
        self._history: list[tuple[float, float, float]] = []  # motion since the put-down
        self._survival = 1.0  # share of the put-down prior that odometry has not driven into walls
        self.w_slow = self.w_fast = 0.0

    def _set_gaussian(self, mean, cov):
        self._settle = 0
        self._strata = None
        self._tracked = None
        self.poses = self.rng.multivariate_normal(mean, cov, size=self.pf.n_particles, method="eigh")
        self.poses[:, 2] = (self.poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
        free = self.map.free.contains(self.poses[:, 0], self.poses[:, 1])
        self.weights = np.where(free, 1.0, 0.0) if free.any() else np.ones(self.n)
        self.weights /= self.weights.sum()
        self._global_prior = False
        self.w_slow = self.w_fast = 0.0

    # -- motion ----------------------------------------------------------------------------
    def _apply_motion(self, rot1, trans, rot2):
        self.poses = sample_motion(self.poses, rot1, trans, rot2, self.config.motion, self.rng, self._strata)
        if self._tracked is not None:
            self._predict_rival_moments(rot1, trans, rot2)
        if self._global_prior and len(self._history) < MAX_HISTORY:
            self._history.append((rot1, trans, rot2))
        x, y = self.poses[:, 0], self.poses[:, 1]
        # the common case, a cloud inside a corridor: one window of the raster, and the weights stand
        free = None if self.map.free.contains_box(x.min(), x.max(), y.min(), y.max()) else self.map.free.contains(x, y)
        if free is not None and not free.all():
            if self._tracked is not None and (~free & self._tracked[2][self._tracked[0]]).any():
                self._tracked = None  # a wall cut a rival mode: its moments are the particles' again
            w = np.where(free, self.weights, 0.0)
            total = w.sum()
            if total <= 0:  # every particle hit a wall: we are lost, start over
                self._go_global(None)
                return
            if self._global_prior:
                self._survival *= total
            self.weights = w / total
        if self._settle > 0:
            self._settle_moves -= 1
            if self._settle_moves <= 0:  # the sharp sightings did not come soon: not worth the large cloud
                self._settle = 0
                self._resample_with_recovery(None, np.zeros(0, np.int64))

    # -- sightings --------------------------------------------------------------------------
    def _apply_sighting(self, z: Sighting, idx: np.ndarray):
        if self._global_prior:
            self._fuse_first_sighting(z, idx)
            return
        w = self._weights_after(z, idx)
        total = float(w.sum())  # = weights @ likelihood: the weights sum to 1
        w_avg = total / self.sensor.peak_density(z) if self.pf.recovery_enabled else 0.0  # scale-free
        ess = total * total / float(w @ w)
        if self._settle == 0 and self.pf.refine_factor > 1 and ess < self.pf.refine_ess_fraction * self.n:
            self._tracked = None  # (a sighting this sharp is one the Gaussians do not resolve either)
            self._refined_update(z, idx, w_avg)  # (a settling cloud is already dense enough)
            return
        # Rival moments where the sighting tells the modes something (it cuts the ESS): a sighting that
        # leaves the weights nearly as they were cannot move a mode's mean by much chance either. Not while
        # a put-down cloud settles: its modes are the arcs a first sighting leaves, whose posterior a Gaussian
        # gets wrong (measured with 20000 particles: TV median 0.013 with them there, 0.005 without).
        rivals = None
        if self.pf.rival_moments and self._settle == 0 and (
                self._tracked is not None or ess * float(self.weights @ self.weights) < RIVAL_ESS_CUT):
            rivals = self._rival_posteriors(z, idx)  # (from the weights before this sighting, which sum to 1)
        prior, self.weights = self.weights, w / total
        self._tracked = None
        if rivals is not None:
            self._take_rival_posteriors(*rivals, prior, total)
        self._update_recovery_averages(w_avg)
        if self._settle > 0:  # still the put-down's large cloud: come down to n once settled, or once its
            self._settle -= 1  # effective size has fallen to what n particles would resample at
            if self._settle == 0 or ess < self.pf.resample_ess_fraction * self.pf.n_particles:
                self._resample_with_recovery(z, idx)
        elif ess < self.pf.resample_ess_fraction * self.n or self._injection_probability() > MIN_INJECTION:
            self._resample_with_recovery(z, idx)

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
        self.poses = np.repeat(old_poses, k, axis=0)
        self.weights = np.repeat(old_w, k) / k
        self._jitter_modes(old_poses, old_w, np.arange(len(self.poses)) // k, bandwidth_n=len(old_poses))
        w = self._weights_after(z, idx)
        self.weights = w / w.sum()
        self._update_recovery_averages(w_avg)
        self._resample_with_recovery(z, idx)

    def _rival_posteriors(self, z: Sighting, idx: np.ndarray):
        """Each rival compact mode's posterior mean and covariance after z, by quasi-Monte Carlo on its Gaussian.

        The weighted particles of a mode give its posterior moments only to
        ~1/sqrt(ESS) of its spread, and on an ambiguous map that error is what
        decides the twins: every later sighting takes mass from the twin whose
        cloud sits off, a little each time and always from the same twin. The
        same integral over evenly spread points of the mode's Gaussian
        (rival_moment_points, common to all modes, so that twins that see the
        same thing move the same) has a far smaller error; the particles then
        get these moments back (the affine map of ``_restore_moments``) and keep
        their own shape (masses: ``_take_rival_posteriors``). A mode the
        sighting pins down much more sharply than the Gaussian's points resolve
        keeps its particle moments (and ``_take_rival_posteriors`` refuses more).
        Rivals: ``_rival_gaussians``, or the tracked Gaussians while rivals are
        tracked. Returns (groups, means, Cholesky factors, which modes, number
        of groups, each mode's prior mass x its Gaussian's mean likelihood), or
        None without two rivals.
        """
        found = self._tracked_gaussians() or self._rival_gaussians()
        if found is None:
            return None
        groups, k, modes, prior_mass, mean, cov = found
        m = self.pf.rival_moment_points
        chol = np.linalg.cholesky(cov[modes] + 1e-10 * np.eye(3))
        points = mean[modes][:, None, :] + normal_points(m, 3, self.rng) @ chol.transpose(0, 2, 1)  # (K, m, 3)
        flat = points.reshape(-1, 3)  # yaw unwrapped around each mode's mean: the likelihood takes cos / sin
        lik = self.sensor.likelihood(flat, z, idx) * self.map.free.contains(flat[:, 0], flat[:, 1])
        lik = lik.reshape(len(modes), m)
        total = lik.sum(1, keepdims=True)
        q = lik / np.maximum(total, 1e-300)
        resolved = (total[:, 0] > 0) & (1.0 / np.maximum((q * q).sum(1), 1e-300) >= m / 8)
        post_mean = (q[:, None, :] @ points)[:, 0]
        d = points - post_mean[:, None, :]
        post_cov = (d * q[:, :, None]).transpose(0, 2, 1) @ d
        evidence = np.zeros(k)  # each mode's prior mass x its Gaussian's mean likelihood: its posterior mass x norm
        evidence[modes] = prior_mass[modes] * total[:, 0] / m
        modes = modes[resolved]
        compact = np.zeros(k, bool)
        compact[modes] = True
        mean[modes] = post_mean[resolved]
        post_chol = np.zeros((k, 3, 3))
        post_chol[modes] = np.linalg.cholesky(post_cov[resolved] + 1e-10 * np.eye(3))
        return groups, mean, post_chol, compact, k, evidence

    def _rival_gaussians(self):
        """(groups, k, rival modes, mass, mean, covariance) of compact modes that compete, or None without two.

        Rivals are compact modes at least RIVAL_SPAN_M from another one (two
        halves of one mode on either side of a label boundary are not).
        """
        x, y, w = self.poses[:, 0], self.poses[:, 1], self.weights
        mx, my = float(w @ x), float(w @ y)  # the weights sum to 1
        if float(w @ (x * x)) - mx * mx < RIVAL_SPREAD_M**2 and float(w @ (y * y)) - my * my < RIVAL_SPREAD_M**2:
            return None  # one mode (with at most a few stray particles): the common case, not worth the moments
        states = self.map.state_index(x, y, self.poses[:, 2])
        k = self.map.n_states + 1
        groups = self._groups(states)
        mass, count, mean, cov = self._moments(self.poses, self.weights, groups, k)
        modes = np.nonzero(self._compact(count, cov))[0]
        gap = np.hypot(*(mean[modes, None, :2] - mean[None, modes, :2]).transpose(2, 0, 1))
        modes = modes[(gap >= RIVAL_SPAN_M).any(1)]
        return None if len(modes) < 2 else (groups, k, modes, mass, mean, cov)

    def _tracked_gaussians(self):
        """The tracked rival modes' Gaussians as ``_rival_gaussians`` gives them, or None without two."""
        if self._tracked is None:
            return None
        groups, k, tracked, mean, cov = self._tracked
        modes = np.nonzero(tracked)[0]
        modes = modes[self._compact(np.full(len(modes), MIN_MODE_PARTICLES), cov[modes])]
        if len(modes) < 2:
            return None
        return groups, k, modes, np.bincount(groups, self.weights, k), mean.copy(), cov

    def _predict_rival_moments(self, rot1, trans, rot2) -> None:
        """Move the tracked rival modes' Gaussians with the linearised odometry model.

        Each mode's particles draw their own motion noise, and the chance in
        those draws moves its sample mean and covariance a little at every
        step; judged on those, twins that see the same thing drift apart at
        every sighting. Their Gaussians move alike, and the next sighting's
        quasi-Monte Carlo update starts from them (the particles then take the
        posterior moments of those Gaussians).
        """
        groups, k, tracked, mean, cov = self._tracked
        modes = np.nonzero(tracked)[0]
        var = np.array(self.config.motion.variances(rot1, trans, rot2))
        heading = mean[modes, 2] + rot1
        c, s = np.cos(heading), np.sin(heading)
        new_mean, new_cov = mean.copy(), cov.copy()
        new_mean[modes] = np.column_stack([mean[modes, 0] + trans * c, mean[modes, 1] + trans * s,
                                           wrap(heading + rot2)])
        f = np.repeat(np.eye(3)[None], len(modes), 0)  # d(pose') / d(pose)
        f[:, 0, 2], f[:, 1, 2] = -trans * s, trans * c
        g = np.zeros((len(modes), 3, 3))  # d(pose') / d(rot1, trans, rot2 noise)
        g[:, 0, 0], g[:, 0, 1], g[:, 1, 0], g[:, 1, 1] = -trans * s, c, trans * c, s
        g[:, 2, 0] = g[:, 2, 2] = 1.0
        new_cov[modes] = f @ cov[modes] @ f.transpose(0, 2, 1) + (g * var) @ g.transpose(0, 2, 1)
        self._tracked = (groups, k, tracked, new_mean, new_cov)

    def _take_rival_posteriors(self, groups, mean, chol, compact, k, evidence, prior, norm) -> None:
        """Give the rival modes of ``_rival_posteriors`` those moments where the particles agree with them.

        A mode takes them where its updated weights still spread over enough
        particles to carry a covariance (an affine map of two or three would
        blow up) and where its particle mean is within chance of the Gaussian's
        (Mahalanobis distance under the mean's standard error, sigma^2 / ESS):
        a mode that is not Gaussian (one a wall or a view edge cuts, say) has a
        posterior its Gaussian gets wrong, and there the particles know better.
        """
        w = self.weights
        mass, _, particle_mean, particle_cov = self._moments(self.poses, w, groups, k)
        ess = mass**2 / np.maximum(np.bincount(groups, w * w, k), 1e-300)
        compact = compact & (ess >= MIN_MODE_PARTICLES)
        modes = np.nonzero(compact)[0]
        d = mean[modes] - particle_mean[modes]
        d[:, 2] = wrap(d[:, 2])
        standard_error = particle_cov[modes] / ess[modes, None, None] + 1e-12 * np.eye(3)
        distance = np.einsum("ki,ki->k", d, np.linalg.solve(standard_error, d[:, :, None])[:, :, 0])
        compact[modes[distance > RIVAL_AGREEMENT_CHI2]] = False
        if not compact.any():
            return
        targets = np.nonzero(compact[groups])[0]
        self._restore_moments(targets, groups[targets], mean, chol, compact, k, (particle_mean, particle_cov))
        if not self.pf.rival_tracking or np.count_nonzero(compact) < 2:
            return
        # masses from the same integral: the particles' own average carries the chance of their draws; but only
        # where the two agree within that chance (a mode a wall or a view edge cuts is not its Gaussian)
        own = mass * norm  # each mode's prior mass x its particles' mean likelihood
        mean_lik = own / np.maximum(np.bincount(groups, prior, k), 1e-300)
        spread = np.bincount(groups, (w * norm - prior * mean_lik[groups]) ** 2, k)  # its chance, squared
        agree = compact & ((evidence - own) ** 2 <= EVIDENCE_AGREEMENT_SIGMA**2 * spread)
        scale = np.ones(k)
        scale[agree] = evidence[agree] / np.maximum(own[agree], 1e-300)
        self.weights = self.weights * scale[groups]
        self.weights /= self.weights.sum()
        self._tracked = (groups, k, compact, mean, chol @ chol.transpose(0, 2, 1))

    def _weights_after(self, z: Sighting, idx: np.ndarray) -> np.ndarray:
        """Unnormalised posterior weights of a sighting."""
        return self.weights * self.sensor.likelihood(self.poses, z, idx)

    def _injection_probability(self) -> float:
        """Augmented MCL: max(0, 1 - w_fast / w_slow) (Probabilistic Robotics Table 8.3), with a dead band.

        Sighting likelihoods vary with range and angle even when the robot is
        well localised; without the dead band (recovery_ratio) that noise alone
        keeps injecting particles at every sign with the same payload, and on
        an ambiguous map those twins then take mass from the true mode.
        """
        if not self.pf.recovery_enabled or self.w_slow <= 0:
            return 0.0
        return max(0.0, 1.0 - self.w_fast / (self.pf.recovery_ratio * self.w_slow))

    def _update_recovery_averages(self, w_avg: float) -> None:
        """Augmented MCL's short- and long-term averages of the sighting likelihood."""
        if not self.pf.recovery_enabled:
            return
        if self.w_slow == 0.0:
            self.w_slow = self.w_fast = w_avg
        else:
            self.w_slow += self.pf.recovery_alpha_slow * (w_avg - self.w_slow)
            self.w_fast += self.pf.recovery_alpha_fast * (w_avg - self.w_fast)

    def _fuse_first_sighting(self, z: Sighting, idx: np.ndarray):
        """Importance sampling from beta * prior + (1 - beta) * sensor proposal."""
        beta = self.pf.defensive_fraction
        draws = self.pf.n_particles * self.pf.first_sighting_oversample
        n_prior = int(round(beta * draws))
        cloud = self._resample(self.weights, self.rng)
        from_cloud = self.poses[cloud[self.rng.integers(0, len(cloud), n_prior)]]
        poses = np.concatenate([from_cloud, self.sensor.sample_poses(z, idx, draws - n_prior, self.rng)])
        proposed = self.sensor.proposal_strata(draws - n_prior, idx)
        strata = np.concatenate([proposed[-1] + 1 + np.arange(n_prior), proposed])
        alive = survives_history(poses, self._history, self.config.motion, self.map.free, self.rng)
        prior = self.prior_density(poses, self._global_lift) * alive / self._survival
        q = beta * prior + (1 - beta) * self.sensor.proposal_density(poses, z, idx)
        lik = self.sensor.likelihood(poses, z, idx)
        w = np.where(q > 0, prior * lik / np.maximum(q, 1e-300), 0.0)
        if w.sum() <= 0:
            return  # nothing consistent: keep the global belief
        self.poses = poses
        self.weights = w / w.sum()
        self._strata = strata
        self._global_prior = False
        # Keep all the draws for the next settle_sightings sightings: the second sighting after a
        # put-down is the sharp one (each mode shrinks ~5x per axis), and a mode's mass factor from it
        # is only as good as the prior particles where it lands; n particles shared by ~10 modes
        # leave ~200 per mode, and their chance spread then biases that mode at every later sighting.
        self._settle, self._settle_moves = self.pf.settle_sightings, self.pf.settle_motion_steps
        if self._settle == 0:
            self._resample_with_recovery(None, idx)  # down to n, every mode keeping its mass

    def _jitter_modes(self, old_poses, old_w, parent: np.ndarray, bandwidth_n: int) -> None:
        """Jitter self.poses (copies of old_poses[parent]) with each parent's mode kernel."""
        states = self.map.state_index(old_poses[:, 0], old_poses[:, 1], old_poses[:, 2])
        self._jitter_groups(old_poses, old_w, states, states[parent], bandwidth_n)

    def _jitter_groups(self, old_poses, old_w, old_states, new_states, bandwidth_n: int | None) -> None:
        """Gaussian kernel jitter, per compact (node, heading) mode, with Silverman's bandwidth (d = 3).

        Vectorised over modes: weighted moments by bincount, batched Cholesky factors gathered per particle.
        """
        k = self.map.n_states + 1  # state -1 (outside free space) becomes the last group
        old_c, new_c = self._groups(old_states), self._groups(new_states)
        _, count, mean, cov = self._moments(old_poses, old_w, old_c, k)
        compact = self._compact(count, cov)
        if not compact.any():
            return
        n_new = np.bincount(new_c, minlength=k)
        n_eff = bandwidth_n * count / len(old_states) if bandwidth_n else n_new
        h = (4.0 / (np.maximum(n_eff, 1.0) * 5.0)) ** (1.0 / 7.0)
        chol = np.linalg.cholesky(cov + 1e-10 * np.eye(3))
        targets = np.nonzero(compact[new_c])[0]
        c = new_c[targets]
        noise = standard_normal(self.rng, 3, len(targets))
        moved = _per_particle_affine(self.poses[targets], chol * h[:, None, None], c, noise, per_particle_offset=True)
        ok = self.map.free.contains(moved[0], moved[1])
        for axis in range(3):
            self.poses[targets[ok], axis] = moved[axis][ok]
        self.poses[:, 2] = wrap(self.poses[:, 2])
        if np.count_nonzero(compact) > 1:  # one mode has no rival whose mass its chance shape could take
            self._restore_moments(targets, c, mean, chol, compact, k)

    def _restore_moments(self, targets, c, old_mean, old_chol, compact, k, current=None) -> None:
        """Give each compact mode's new particles the mean and covariance the mode had before resampling.

        Resampling moves a mode's sample mean by chance and the kernel widens it
        by (1 + h^2); left alone, that chance shape decides the mode's mass at
        every later sighting (the twin whose cloud happens to sit nearer the
        truth keeps gaining). An affine map per mode, x -> m + L_old L_new^-1 (x - m_new),
        keeps what the weighted cloud said and only the diversity of the jitter.
        ``current``: the modes' (k, 3) means and (k, 3, 3) covariances now, when the caller has them.
        """
        modes = np.nonzero(compact)[0]
        slot = np.full(k, -1)
        slot[modes] = np.arange(len(modes))
        j = slot[c]  # targets are exactly the new particles of compact modes
        sub = self.poses[targets]
        if current is None:
            _, _, mean, cov = self._moments(sub, self.weights[targets], j, len(modes))
        else:
            mean, cov = current[0][modes], current[1][modes]
        gain = old_chol[modes] @ np.linalg.inv(np.linalg.cholesky(cov + 1e-10 * np.eye(3)))
        d = (sub[:, 0] - mean[j, 0], sub[:, 1] - mean[j, 1], wrap(sub[:, 2] - mean[j, 2]))
        moved = _per_particle_affine(old_mean[modes], gain, j, d)
        inside = self.map.free.contains(moved[0], moved[1])
        for axis in range(3):
            self.poses[targets[inside], axis] = moved[axis][inside]
        self.poses[:, 2] = wrap(self.poses[:, 2])

    def _groups(self, states: np.ndarray) -> np.ndarray:
        """Mode index per particle: its (node, heading) state, and state -1 (outside free space) last."""
        return np.where(states >= 0, states, self.map.n_states)

    @staticmethod
    def _moments(poses, weights, groups, k) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(mass, count, mean (k, 3), covariance (k, 3, 3)) of each mode, by bincount; yaw circular.

        Column by column (the poses are stored column-major); float32 sin / cos for the circular mean, as in
        ``weighted_pose_stats``.
        """
        w = weights + 1e-300
        mass = np.bincount(groups, w, k)
        count = np.bincount(groups, minlength=k)
        inv = 1.0 / np.maximum(mass, 1e-300)
        x, y, t = poses[:, 0], poses[:, 1], poses[:, 2]
        t32 = t.astype(np.float32)
        mean = np.column_stack([np.bincount(groups, w * x, k) * inv, np.bincount(groups, w * y, k) * inv,
                                np.arctan2(np.bincount(groups, w * np.sin(t32), k),
                                           np.bincount(groups, w * np.cos(t32), k))])
        d = (x - mean[groups, 0], y - mean[groups, 1], wrap(t - mean[groups, 2]))
        wd = [w * di for di in d]
        cov = np.empty((k, 3, 3))
        for a in range(3):
            for b in range(a, 3):
                cov[:, a, b] = cov[:, b, a] = np.bincount(groups, wd[a] * d[b], k) * inv
        return mass, count, mean, cov

    @staticmethod
    def _compact(count, cov) -> np.ndarray:
        """Modes with enough particles and a small spread: a Gaussian describes them."""
        return ((count >= MIN_MODE_PARTICLES) & (cov[:, 0, 0] <= COMPACT_STD_M**2)
                & (cov[:, 1, 1] <= COMPACT_STD_M**2) & (cov[:, 2, 2] <= COMPACT_STD_RAD**2))

    def _resample_with_recovery(self, z: Sighting | None, idx: np.ndarray):
        states = self.map.state_index(self.poses[:, 0], self.poses[:, 1], self.poses[:, 2])
        size = len(self.poses) if self._settle > 0 else self.pf.n_particles
        if self.pf.resampler == "state_stratified":
            keep, new_w = state_stratified_resample(self.weights, states, self.rng, size)
        else:
            keep, new_w = self._resample(self.weights, self.rng, size), None
        self._strata = None
        old_poses, old_w = self.poses, self.weights
        self.poses = self.poses[keep]
        self.weights = np.full(self.n, 1.0 / self.n) if new_w is None else new_w
        if self._tracked is not None:  # the new particles are their ancestors' modes (jitter keeps the moments)
            self._tracked = (self._tracked[0][keep], *self._tracked[1:])
        if self.pf.regularise:
            # Regularised PF (Musso et al. 2001): resampling duplicates the particles that happened
            # to fit; kernel jitter per mode lets a cloud move off its ancestors.
            self._jitter_groups(old_poses, old_w, states, states[keep], bandwidth_n=None)
        if z is None:
            return
        p_inject = self._injection_probability()
        k = int(self.rng.binomial(self.n, p_inject)) if p_inject > 0 else 0
        if k == 0:
            return
        fresh = self.sensor.sample_poses(z, idx, k, self.rng)
        ok = self.map.free.contains(fresh[:, 0], fresh[:, 1])
        fresh = fresh[ok]
        if len(fresh):
            self._tracked = None
            slots = self.rng.choice(self.n, len(fresh), replace=False)
            self.poses[slots] = fresh
            self.injected += len(fresh)

    # -- belief ------------------------------------------------------------------------------
    def _distribution(self, s: np.ndarray) -> np.ndarray:
        ok = s >= 0
        dist = np.bincount(s[ok], weights=self.weights[ok], minlength=self.map.n_states)
        total = dist.sum()
        return dist / total if total > 0 else np.full(self.map.n_states, 1.0 / self.map.n_states)

    def weighted_poses(self) -> tuple[np.ndarray, np.ndarray]:
        return self.poses, self.weights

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
