"""A multi-hypothesis factor-graph estimator on gtsam: a bank of fixed-lag smoothers over Pose2.

Each hypothesis is one data association history: a gtsam
IncrementalFixedLagSmoother whose variables are the poses at which signs were
seen. Odometry between two sightings becomes one BetweenFactorPose2 (the
increments composed, their covariance propagated to first order); a sighting
of a known sign becomes a KnownLandmarkFactorPose2 (the sign centre measured in
the robot frame) and, when the sign's yaw was measured, a yaw-only prior
(sign yaw minus relative yaw). Both use a robust (Huber) noise model, so a
misread that slips through pulls the estimate little.

Multi-modality lives in the bank, not in one Gaussian:
- after a put-down, with no idea where the robot is, the bank is empty (a
  uniform belief); the first sighting makes every sign with that payload (and
  both yaw solutions of the planar pose flip) propose a pose, weighted by the
  put-down prior, the sign's visibility from there and the survival of the
  odometry since the put-down driven back from it through the corridors;
- a sighting weights every hypothesis by its predictive likelihood (the same
  ambiguous multi-sign model as the particle filter, averaged over the
  hypothesis's Gaussian) and branches one that two signs with the payload
  explain; odometry that drives a hypothesis into a wall weighs it down;
- hypotheses lighter than prune_ratio of the best are dropped, those closer
  than merge_distance_m / merge_angle_deg are merged, at most max_hypotheses;
- a kidnap nobody announced: when no hypothesis explains a sighting, sign
  proposals join the bank with the prior mass unannounced_kidnap_prior;
- beside the bank, the mass of "anywhere" (``anywhere``): after a put-down's
  first sighting, the chance that it was a misread (the floor against the
  sighting's evidence under the uniform prior: 0.31 for one STOP read at
  G on DIEM, where the exact filter says 0.30), or an operator pose's doubt;
  each later sighting weighs it by its likelihood under a uniform pose;
- negative information: each hypothesis weighed by its Gaussian's mean factor.

Why a bank and not gtsam's hybrid graphs: the hypotheses here differ in which
landmark a factor refers to (and after a put-down, in where the graph starts),
so each one is an ordinary graph; a bank keeps every hypothesis's update at
one small incremental smoother step (~0.1 ms), prunes by weight with no
discrete elimination, and branches only on the rare sighting two signs explain.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np

from ..records import Belief, Sighting
from .base import Estimator, EstimatorConfig
from .fg_bank import (
    Hypothesis,
    bank_state_mass,
    log_weights,
    new_hypothesis,
    normalise,
    pruned_and_merged,
    read_back,
    uniform_evidence,
    weighed_anywhere,
)
from .fg_config import FactorGraphConfig
from .fg_measurements import (
    adjoint_of_inverse,
    compose,
    predictive_likelihood,
    proposal_weights,
    proposals,
    samples_of,
    sighting_factors,
)
from .motion import increment_covariance, survives_history

PRIOR_SIGMAS = (5.0, 5.0, math.pi)  # weak prior on a proposal's first pose: the sighting factors decide
SET_POSE_MIN_VAR = 1e-6
MIN_INCREMENT_VAR = 1e-6  # keeps a short odometry factor well conditioned


class FactorGraphEstimator(Estimator):
    name = "fg"

    def __init__(self, model, rng, config: EstimatorConfig | None = None, fg_config: FactorGraphConfig | None = None):
        super().__init__(model, rng, config)
        self.fg = fg_config or FactorGraphConfig()
        # fixed draws: the Gaussian of a hypothesis is read through the same standard normals every time,
        # so beliefs are deterministic and cheap (no generator state consumed by belief())
        self._normals = rng.standard_normal((self.fg.samples, 3))
        self._huber = gtsam.noiseModel.mEstimator.Huber.Create(self.fg.huber_k)
        self.hypotheses: list[Hypothesis] = []
        self.anywhere = 0.0  # mass of "anywhere in free space" (every sighting since the put-down a misread)
        self.branches = 0
        self.recoveries = 0
        self._go_global(None)

    # -- the odometry since the last key, shared by every hypothesis ------------------------
    def _reset_increment(self) -> None:
        self._delta = np.zeros(3)
        self._delta_cov = np.zeros((3, 3))
        self._moved = False

    def _apply_motion(self, rot1, trans, rot2):
        d, cov_d = increment_covariance(rot1, trans, rot2, self.config.motion)
        ad = adjoint_of_inverse(d)
        self._delta = compose(self._delta[None, :], d)[0]
        self._delta_cov = ad @ self._delta_cov @ ad.T + cov_d
        self._moved = True
        if self._global:
            self._history.append((rot1, trans, rot2))
            return
        self._weigh_free_space()

    def _predicted(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, 3) poses and (H, 3, 3) covariances of every hypothesis now."""
        if not self.hypotheses:
            return np.zeros((0, 3)), np.zeros((0, 3, 3))
        key_pose = np.array([h.key_pose for h in self.hypotheses])
        key_cov = np.array([h.key_cov for h in self.hypotheses])
        ad = adjoint_of_inverse(self._delta)
        return compose(key_pose, self._delta), ad @ key_cov @ ad.T + self._delta_cov

    def _samples(self, poses: np.ndarray, covs: np.ndarray) -> np.ndarray:
        """(H, S, 3) poses drawn through the fixed normals from each hypothesis's Gaussian."""
        return samples_of(poses, covs, self._normals)

    def _weigh_free_space(self) -> None:
        """A hypothesis driven into walls loses the weight of the share of it that went there.

        The share inside free space is credited as full from region_credit up and
        charged only when it falls (not again while it stays), since the Gaussian
        itself is not truncated at the walls. When every hypothesis is wholly in
        the walls, the robot is lost: the belief goes global, as the PF's does.
        """
        if not self.hypotheses:
            return
        poses, covs = self._predicted()
        pts = self._samples(poses, covs)
        inside = self.map.free.contains(pts[..., 0].ravel(), pts[..., 1].ravel()).reshape(pts.shape[:2])
        frac = inside.mean(1)
        if not frac.any():
            self._go_global(None)
            return
        credit = np.minimum(frac / self.fg.region_credit, 1.0)
        for h, f in zip(self.hypotheses, credit, strict=True):
            if f < h.free_fraction:
                h.log_weight += math.log(max(f / h.free_fraction, 1e-6))
            h.free_fraction = max(f, 1.0 / self.fg.samples)
        self._normalise()

    # -- priors ------------------------------------------------------------------------------
    def _go_global(self, lift_pose):
        self.hypotheses = []
        self.anywhere = 0.0
        self._global = True
        self._global_lift = lift_pose
        self._history: list = []  # odometry increments and negative-information windows since the put-down
        self._reset_increment()

    def _set_gaussian(self, mean, cov):
        cov = cov + SET_POSE_MIN_VAR * np.eye(3)
        self._reset_increment()
        self.hypotheses = [new_hypothesis(np.asarray(mean, float), cov, 0.0, self.fg.lag_keys)]
        self.anywhere = self.config.operator_pose_doubt  # the operator's pose is evidence: a share stays anywhere
        self._global = False

    def _add_key(self, h: Hypothesis, z: Sighting | None, sign: int, pose: np.ndarray) -> None:
        """Odometry since the last key and the sighting of ``sign`` (if any) into h's smoother.

        Without motion since the last key the sighting's factors go on that key.
        """
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        stamps = gtsam.FixedLagSmootherKeyTimestampMap()
        k = h.key
        if self._moved:
            k = h.key + 1
            noise = gtsam.noiseModel.Gaussian.Covariance(self._delta_cov + MIN_INCREMENT_VAR * np.eye(3))
            graph.add(gtsam.BetweenFactorPose2(h.key, k, gtsam.Pose2(*self._delta), noise))
            values.insert(k, gtsam.Pose2(*pose))
            stamps.insert((k, float(k)))
        elif z is None:
            return
        if z is not None:
            graph.push_back(sighting_factors(self.sensor, self._huber, k, z, sign, pose[2]))
            h.signs.append(int(sign))
        h.smoother.update(graph, values, stamps)
        h.key = k
        read_back(h)
        h.free_fraction = 1.0

    # -- sightings ---------------------------------------------------------------------------------
    def _apply_sighting(self, z: Sighting, idx: np.ndarray):
        if self._global:
            self._seed_from_sighting(z, idx, self._global_lift, with_history=True)
        else:
            self._fuse(z, idx)

    def _fuse(self, z: Sighting, idx: np.ndarray) -> None:
        poses, covs = self._predicted()
        lik = predictive_likelihood(self.sensor, poses, covs, self._normals, z, idx, self.fg.region_credit)
        floor = self.sensor.floor(z)
        evidence = floor + lik.sum(1)  # (H,) predictive likelihood of the sighting under each hypothesis
        self._evidence = float(np.exp(self._log_weights()) @ evidence)
        self.anywhere = weighed_anywhere(self.anywhere, uniform_evidence(self.sensor, self.map.free.area_m2, z, idx),
                                         self._evidence)
        surprised = self._evidence < self.fg.surprise_ratio * floor
        children: list[Hypothesis] = []
        for i, h in enumerate(self.hypotheses):
            best = float(lik[i].max())
            if best <= 0.0:  # this hypothesis cannot see any such sign: a misread under it
                h.log_weight += math.log(floor)
                self._add_key(h, None, -1, poses[i])
                children.append(h)
                continue
            chosen = np.nonzero(lik[i] >= self.fg.branch_ratio * best)[0]
            chosen = chosen[np.argsort(-lik[i, chosen])]
            base = h.log_weight
            for rank, c in enumerate(chosen):
                child = h if rank == 0 else self._branch(h, poses[i], covs[i])
                child.log_weight = base + math.log(floor / len(chosen) + lik[i, c])
                self._add_key(child, z, int(idx[c]), poses[i])
                children.append(child)
            self.branches += len(chosen) - 1
        self.hypotheses = children
        self._reset_increment()
        if surprised and self.fg.unannounced_kidnap_prior > 0:
            self.recoveries += 1
            self._seed_from_sighting(z, idx, None, with_history=False, prior_mass=self.fg.unannounced_kidnap_prior)
        self._normalise()
        self._prune_and_merge()

    def _apply_unseen(self, window) -> None:
        """Negative information: each hypothesis weighed by its Gaussian's mean factor (through the fixed normals).

        While global the window joins the history that weighs the first sighting's proposals.
        """
        if self._global:
            self._history.append(window)
            return
        self._weigh_by(lambda poses: self.unseen.factor(poses, window), 1.0)

    def _apply_scan(self, scan) -> None:
        """Each hypothesis weighed by the scan's mean likelihood over its Gaussian; "anywhere" keeps its share
        (a scan says nothing of where no hypothesis is)."""
        self._weigh_by(lambda poses: np.exp(self.scan_model.log_likelihood(poses, scan)), None)

    def _weigh_by(self, factor_at, anywhere_factor: float | None) -> None:
        """Each hypothesis weighed by ``factor_at``'s mean over its Gaussian (through the fixed normals),
        "anywhere" by ``anywhere_factor`` against the bank's (None: it keeps its share)."""
        if not self.hypotheses:
            return
        pts = self._samples(*self._predicted())
        factor = factor_at(pts.reshape(-1, 3)).reshape(pts.shape[:2]).mean(1)
        if anywhere_factor is not None:
            self.anywhere = weighed_anywhere(self.anywhere, anywhere_factor,
                                             float(np.exp(self._log_weights()) @ factor))
        for h, f in zip(self.hypotheses, factor, strict=True):
            h.log_weight += math.log(max(float(f), 1e-300))
        self._normalise()
        self._prune_and_merge()

    def _associate(self, z: Sighting, parsed):
        """The bank's association, less the share of "anywhere" (where no sign is likely to be the one read)."""
        found = super()._associate(z, parsed)
        keep = 1.0 - self.anywhere
        return type(found)({k: p * keep for k, p in found.probability.items()},
                           {k: p * keep for k, p in found.at_node.items()})

    def _branch(self, h: Hypothesis, pose: np.ndarray, cov: np.ndarray) -> Hypothesis:
        """A copy of h for another association: a fresh smoother starting from h's Gaussian now."""
        child = new_hypothesis(pose, cov, h.log_weight, self.fg.lag_keys)
        child.signs = list(h.signs)
        return child

    def _seed_from_sighting(self, z: Sighting, idx: np.ndarray, lift_pose, with_history: bool,
                            prior_mass: float = 1.0) -> None:
        """Every sign with the payload (and each planar-flip yaw) proposes a pose, weighed by its evidence under
        the put-down prior (``fg_measurements.proposal_weights``); the bank grows from those."""
        poses, signs, shares = proposals(self.sensor, z, idx, self.fg.proposal_samples, self.fg.cone_step_deg,
                                         self.rng)
        if len(poses) == 0:
            return
        history = self._history if with_history else []
        weight, ok = proposal_weights(poses, signs, shares, z, self.sensor, self.map.free,
                                      lambda flat: self.prior_density(flat, lift_pose),
                                      lambda flat: survives_history(flat, history, self.config.motion, self.map.free,
                                                                    self.rng, self.unseen) if history else None)
        if weight.sum() <= 0:
            return  # nothing consistent with the prior: keep the belief as it is
        if self._global:  # what the sighting says against a misread (the floor, under the uniform prior)
            floor = self.sensor.floor(z)
            self.anywhere = floor / (floor + float(weight.sum()))
        else:
            weight = weight * prior_mass  # joins a bank weighted by its own predictive likelihoods
        self._global = False
        self._history = []
        for p, sign, w, good in zip(poses, signs, weight, ok, strict=True):
            if w <= 0:
                continue
            centre = p[good].mean(0) if good.any() else p.mean(0)
            centre[2] = math.atan2(np.sin(p[good, 2]).mean(), np.cos(p[good, 2]).mean()) if good.any() else p[0, 2]
            h = new_hypothesis(centre, np.diag(PRIOR_SIGMAS) ** 2, math.log(w), self.fg.lag_keys,
                               sighting_factors(self.sensor, self._huber, 0, z, int(sign), centre[2]))
            h.signs.append(int(sign))
            self.hypotheses.append(h)
        self._reset_increment()
        self._normalise()
        self._prune_and_merge()

    @property
    def is_global(self) -> bool:
        return self._global

    # -- bank upkeep (``fg_bank``) ------------------------------------------------------------------
    def _log_weights(self) -> np.ndarray:
        return log_weights(self.hypotheses)

    def _normalise(self) -> None:
        normalise(self.hypotheses)

    def _prune_and_merge(self) -> None:
        self.hypotheses = pruned_and_merged(self.hypotheses, self.fg)

    # -- belief ---------------------------------------------------------------------------------
    @property
    def poses(self) -> np.ndarray:
        """Hypothesis means (for the particles topic and plots); empty while the belief is global."""
        return self._predicted()[0]

    def weighted_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Each hypothesis's Gaussian through the fixed normals, weighted by the hypothesis weight."""
        if not self.hypotheses:
            return np.zeros((0, 3)), np.zeros(0)
        pts = self._samples(*self._predicted())
        w = np.repeat(np.exp(self._log_weights()) / pts.shape[1], pts.shape[1])
        return pts.reshape(-1, 3), w / w.sum()

    def belief(self) -> Belief:
        n = self.map.n_states
        if not self.hypotheses:
            dist = self._uniform_distribution()
            mean = self.lift_pose.copy() if self.lift_pose is not None else self._free_centroid()
            cov = np.diag([1e4, 1e4, math.pi**2])
            return self._belief_from(dist, mean, cov, 0.0, True)
        poses, covs = self._predicted()
        pts = self._samples(poses, covs)
        states = self.map.state_index(pts[..., 0].ravel(), pts[..., 1].ravel(), pts[..., 2].ravel())
        states = states.reshape(pts.shape[:2])
        w = np.exp(self._log_weights())
        dist = bank_state_mass(states, w, n)
        dist = dist / dist.sum() if dist.sum() > 0 else self._uniform_distribution()
        if self.anywhere > 0:
            dist = (1.0 - self.anywhere) * dist + self.anywhere * self._uniform_distribution()
        best_state = int(np.argmax(dist))
        share = (states == best_state).mean(1) * w
        top = int(np.argmax(share))
        ess = 1.0 / float((w**2).sum())
        return self._belief_from(dist, poses[top], covs[top], ess, False)

    def _uniform_distribution(self) -> np.ndarray:
        return self.map.index.uniform_state_mass()[0]

    def _free_centroid(self) -> np.ndarray:
        return self.map.index.uniform_state_mass()[1]
