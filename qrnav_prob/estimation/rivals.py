"""Rival modes of a particle cloud (twins that see the same thing): their moments and masses from their Gaussians.

On an ambiguous map a particle filter decides how much each twin mode is
worth from a few hundred particles per mode, and the chance in those
particles (a mode's mean is off by ~sigma / sqrt(ESS)) is turned by every
later sighting into mass for one twin and against the others. The tracker:

- ``posteriors``: each rival compact mode's posterior mean and covariance
  after a sighting, by randomised quasi-Monte Carlo on its Gaussian (the same
  points for every mode, so that twins that see the same thing move the same);
- ``take``: the particles get those moments back by an affine map per mode
  (keeping their own shape), and, where the two agree within the particles'
  chance, each mode's mass factor from the same integral; the modes' Gaussians
  are then tracked;
- ``predict``: tracked Gaussians move with the linearised odometry model, not
  with their particles' chance draws; the next sighting starts from them.

A wall cutting a tracked mode, an injection or a refined (very sharp) update
ends tracking (``reset``). Mode identity is the particles' ancestry
(``reindex`` after resampling).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..angles import wrap
from ..records import Sighting
from ..settings import Settings, param
from .modes import MIN_MODE_PARTICLES, cholesky, compact, groups_of, moments, restore_moments
from .motion import MotionModelConfig, move_gaussians
from .quasi_random import normal_points

RIVAL_SPAN_M = 1.0  # modes closer than this are not rivals (twin signs stand metres apart)
RIVAL_AGREEMENT_CHI2 = 11.3  # chi-square, 3 dof, 1%: a Gaussian posterior mean farther from the particles' is refused
RIVAL_ESS_CUT = 0.9  # rival moments only for a sighting that cuts the ESS below this share of what it was
RIVAL_SPREAD_M = 0.3  # rivals need a cloud this spread (std in x or y): mass p at distance d gives d sqrt(p (1 - p))
RIVAL_CUT_SHARE = 0.01  # a wall taking more than this share of a tracked mode's mass ends tracking
EVIDENCE_AGREEMENT_SIGMA = 3.0  # a rival's Gaussian mass factor is taken within this many of its particles' errors


@dataclass(frozen=True)
class RivalConfig(Settings):
    moments: bool = param(True, "rival modes take their posterior mean / covariance from quasi-Monte Carlo")
    points: int = param(256, "quasi-Monte Carlo points per rival mode (512: the same TV figures, 1.5x the cost)",
                        lo=64)
    tracking: bool = param(True, "while rivals compete: their masses from the same integral, moments through motion")


@dataclass
class TrackedRivals:
    """The rival Gaussians the filter carries: per particle its mode, and per mode whether tracked, mean, cov."""

    groups: np.ndarray  # (N,) mode per particle
    k: int  # number of modes (states + 1)
    tracked: np.ndarray  # (k,) bool
    mean: np.ndarray  # (k, 3)
    cov: np.ndarray  # (k, 3, 3)


@dataclass
class RivalPosteriors:
    """What ``posteriors`` found: the rival modes' posterior Gaussians and their evidence under the sighting."""

    groups: np.ndarray
    mean: np.ndarray  # (k, 3)
    chol: np.ndarray  # (k, 3, 3) Cholesky factors of the posterior covariances
    compact: np.ndarray  # (k,) the modes resolved by the points
    k: int
    evidence: np.ndarray  # (k,) each mode's prior mass x its Gaussian's mean likelihood


class RivalTracker:
    def __init__(self, cfg: RivalConfig, sensor, free, motion: MotionModelConfig, n_states: int):
        self.cfg = cfg
        self.sensor = sensor
        self.free = free
        self.motion = motion
        self.n_states = n_states
        self.tracked: TrackedRivals | None = None

    @property
    def active(self) -> bool:
        return self.tracked is not None

    def reset(self) -> None:
        """Stop tracking: each mode's moments are its particles' again."""
        self.tracked = None

    def reindex(self, keep: np.ndarray) -> None:
        """After resampling: each new particle belongs to its ancestor's mode (jitter keeps the moments)."""
        if self.tracked is not None:
            self.tracked.groups = self.tracked.groups[keep]

    def cut_by(self, outside: np.ndarray, weights: np.ndarray) -> None:
        """Particles that left free space: a wall that cut a tracked mode's mass (more than a stray particle's
        share, RIVAL_CUT_SHARE of it) ends tracking, as that mode is no longer its Gaussian."""
        t = self.tracked
        if t is None or not (outside & t.tracked[t.groups]).any():
            return
        lost = np.bincount(t.groups[outside], weights[outside], t.k)
        mass = np.bincount(t.groups, weights, t.k)
        if (lost[t.tracked] > RIVAL_CUT_SHARE * mass[t.tracked]).any():
            self.tracked = None

    def predict(self, rot1: float, trans: float, rot2: float) -> None:
        """Move the tracked rival modes' Gaussians with the linearised odometry model.

        Each mode's particles draw their own motion noise, and the chance in
        those draws moves its sample mean and covariance a little at every
        step; judged on those, twins that see the same thing drift apart at
        every sighting. Their Gaussians move alike.
        """
        t = self.tracked
        if t is None:
            return
        modes = np.nonzero(t.tracked)[0]
        mean, cov = t.mean.copy(), t.cov.copy()
        mean[modes], cov[modes] = move_gaussians(t.mean[modes], t.cov[modes], rot1, trans, rot2, self.motion)
        t.mean, t.cov = mean, cov

    # -- a sighting -----------------------------------------------------------------------------
    def wants(self, ess_cut: float) -> bool:
        """Whether a sighting is worth the moments: rivals are tracked, or it cut the ESS enough."""
        return self.cfg.moments and (self.tracked is not None or ess_cut < RIVAL_ESS_CUT)

    def posteriors(self, poses, weights, z: Sighting, idx: np.ndarray,
                   rng: np.random.Generator) -> RivalPosteriors | None:
        """Each rival compact mode's posterior mean and covariance after z, by quasi-Monte Carlo on its Gaussian.

        Rivals: the tracked Gaussians while rivals are tracked, else the
        compact modes at least RIVAL_SPAN_M from another one. A mode the
        sighting pins down much more sharply than the Gaussian's points
        resolve keeps its particle moments. None without two rivals.
        ``weights`` are the weights before this sighting (they sum to 1).
        """
        found = self._tracked_gaussians(weights) or self._rival_gaussians(poses, weights)
        if found is None:
            return None
        groups, k, modes, prior_mass, mean, cov = found
        m = self.cfg.points
        chol = cholesky(cov[modes])
        points = mean[modes][:, None, :] + normal_points(m, 3, rng) @ chol.transpose(0, 2, 1)  # (K, m, 3)
        flat = points.reshape(-1, 3)  # yaw unwrapped around each mode's mean: the likelihood takes cos / sin
        lik = self.sensor.likelihood(flat, z, idx) * self.free.contains(flat[:, 0], flat[:, 1])
        lik = lik.reshape(len(modes), m)
        total = lik.sum(1, keepdims=True)
        q = lik / np.maximum(total, 1e-300)
        resolved = (total[:, 0] > 0) & (1.0 / np.maximum((q * q).sum(1), 1e-300) >= m / 8)
        post_mean = (q[:, None, :] @ points)[:, 0]
        d = points - post_mean[:, None, :]
        post_cov = (d * q[:, :, None]).transpose(0, 2, 1) @ d
        evidence = np.zeros(k)
        evidence[modes] = prior_mass[modes] * total[:, 0] / m
        modes = modes[resolved]
        is_compact = np.zeros(k, bool)
        is_compact[modes] = True
        mean[modes] = post_mean[resolved]
        post_chol = np.zeros((k, 3, 3))
        post_chol[modes] = cholesky(post_cov[resolved])
        return RivalPosteriors(groups, mean, post_chol, is_compact, k, evidence)

    def take(self, found: RivalPosteriors, poses, weights, prior, norm: float) -> np.ndarray:
        """Give the rival modes those moments where the particles agree with them; returns the new weights.

        A mode takes them where its updated weights still spread over enough
        particles to carry a covariance (an affine map of two or three would
        blow up) and where its particle mean is within chance of the Gaussian's
        (Mahalanobis distance under the mean's standard error, sigma^2 / ESS):
        a mode that is not Gaussian (one a wall or a view edge cuts, say) has a
        posterior its Gaussian gets wrong, and there the particles know better.
        ``poses`` are changed in place; ``prior`` are the weights before the
        sighting, ``norm`` the sum of prior x likelihood.
        """
        groups, mean, chol, is_compact, k = found.groups, found.mean, found.chol, found.compact.copy(), found.k
        w = weights
        mass, _, particle_mean, particle_cov = moments(poses, w, groups, k)
        ess = mass**2 / np.maximum(np.bincount(groups, w * w, k), 1e-300)
        is_compact &= ess >= MIN_MODE_PARTICLES
        modes = np.nonzero(is_compact)[0]
        d = mean[modes] - particle_mean[modes]
        d[:, 2] = wrap(d[:, 2])
        standard_error = particle_cov[modes] / ess[modes, None, None] + 1e-12 * np.eye(3)
        distance = np.einsum("ki,ki->k", d, np.linalg.solve(standard_error, d[:, :, None])[:, :, 0])
        is_compact[modes[distance > RIVAL_AGREEMENT_CHI2]] = False
        if not is_compact.any():
            return weights
        targets = np.nonzero(is_compact[groups])[0]
        restore_moments(poses, weights, targets, groups[targets], mean, chol, is_compact, k, self.free,
                        (particle_mean, particle_cov))
        if not self.cfg.tracking or np.count_nonzero(is_compact) < 2:
            return weights
        # masses from the same integral: the particles' own average carries the chance of their draws; but only
        # where the two agree within that chance (a mode a wall or a view edge cuts is not its Gaussian)
        own = mass * norm  # each mode's prior mass x its particles' mean likelihood
        mean_lik = own / np.maximum(np.bincount(groups, prior, k), 1e-300)
        spread = np.bincount(groups, (w * norm - prior * mean_lik[groups]) ** 2, k)  # its chance, squared
        agree = is_compact & ((found.evidence - own) ** 2 <= EVIDENCE_AGREEMENT_SIGMA**2 * spread)
        scale = np.ones(k)
        scale[agree] = found.evidence[agree] / np.maximum(own[agree], 1e-300)
        weights = weights * scale[groups]
        weights /= weights.sum()
        self.tracked = TrackedRivals(groups, k, is_compact, mean, chol @ chol.transpose(0, 2, 1))
        return weights

    # -- which modes are rivals ----------------------------------------------------------------------
    def _rival_gaussians(self, poses, weights):
        """(groups, k, rival modes, mass, mean, covariance) of compact modes that compete, or None without two."""
        x, y = np.ascontiguousarray(poses[:, 0]), np.ascontiguousarray(poses[:, 1])
        var_x, var_y = kernels.position_variances(x, y, np.ascontiguousarray(weights, float))
        if var_x < RIVAL_SPREAD_M**2 and var_y < RIVAL_SPREAD_M**2:
            return None  # one mode (with at most a few stray particles): the common case, not worth the moments
        states = self.sensor.map.state_index(x, y, poses[:, 2])
        k = self.n_states + 1
        groups = groups_of(states, self.n_states)
        mass, count, mean, cov = moments(poses, weights, groups, k)
        modes = np.nonzero(compact(count, cov))[0]
        gap = np.hypot(*(mean[modes, None, :2] - mean[None, modes, :2]).transpose(2, 0, 1))
        modes = modes[(gap >= RIVAL_SPAN_M).any(1)]
        return None if len(modes) < 2 else (groups, k, modes, mass, mean, cov)

    def _tracked_gaussians(self, weights):
        """The tracked rival modes' Gaussians as ``_rival_gaussians`` gives them, or None without two."""
        t = self.tracked
        if t is None:
            return None
        modes = np.nonzero(t.tracked)[0]
        modes = modes[compact(np.full(len(modes), MIN_MODE_PARTICLES), t.cov[modes])]
        if len(modes) < 2:
            return None
        return t.groups, t.k, modes, np.bincount(t.groups, weights, t.k), t.mean.copy(), t.cov
