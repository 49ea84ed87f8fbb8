"""The factor graph's bank of hypotheses: their records, weights, pruning and merging, and the mass of "anywhere".

Plain functions over a list of ``Hypothesis``; the estimator (``factor_graph``) owns the list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import gtsam
import numpy as np

from ..angles import wrap
from ..records import Sighting
from .fg_config import FactorGraphConfig


@dataclass
class Hypothesis:
    """One association history: its smoother, the pose of its last key and what odometry added since."""

    smoother: gtsam.IncrementalFixedLagSmoother
    key: int
    key_pose: np.ndarray  # (3,) estimate of the last key
    key_cov: np.ndarray  # (3, 3) its marginal covariance (right perturbation)
    log_weight: float
    free_fraction: float = 1.0  # share of its Gaussian in free space at the last check
    signs: list[int] = field(default_factory=list)  # sign index per sighting fused (for tests and reports)



def log_weights(hypotheses: list[Hypothesis]) -> np.ndarray:
    return np.array([h.log_weight for h in hypotheses])


def normalise(hypotheses: list[Hypothesis]) -> None:
    """Log weights that sum (in probability) to 1, in place."""
    if not hypotheses:
        return
    lw = log_weights(hypotheses)
    lw = lw - lw.max()
    lw -= math.log(np.exp(lw).sum())
    for h, v in zip(hypotheses, lw, strict=True):
        h.log_weight = float(v)


def pruned_and_merged(hypotheses: list[Hypothesis], fg: FactorGraphConfig) -> list[Hypothesis]:
    """Heaviest first: lighter than prune_ratio of the best dropped, near twins merged (the heavier keeps its
    smoother and takes the weight), at most max_hypotheses; normalised."""
    if not hypotheses:
        return hypotheses
    hypotheses = sorted(hypotheses, key=lambda h: -h.log_weight)
    floor = hypotheses[0].log_weight + math.log(fg.prune_ratio) if fg.prune_ratio > 0 else -np.inf
    kept: list[Hypothesis] = []
    angle = math.radians(fg.merge_angle_deg)
    for h in hypotheses:
        if h.log_weight < floor:
            break
        twin = next((k for k in kept if np.hypot(*(k.key_pose[:2] - h.key_pose[:2])) <= fg.merge_distance_m
                     and abs(wrap(k.key_pose[2] - h.key_pose[2])) <= angle), None)
        if twin is not None:
            twin.log_weight = float(np.logaddexp(twin.log_weight, h.log_weight))
            continue
        if len(kept) < fg.max_hypotheses:
            kept.append(h)
    normalise(kept)
    return kept


def uniform_evidence(sensor, free_area_m2: float, z: Sighting, idx: np.ndarray) -> float:
    """p(z) under "anywhere": the misread floor plus each candidate sign's likelihood averaged over free space.

    A sign's likelihood integrates over poses to its range (the polar
    Jacobian; times the readable cone when the sign's yaw is not used).
    """
    per_sign = z.range_m * (1.0 if sensor.uses_yaw(z) else 2.0 * sensor.readable)
    return sensor.floor(z) + len(idx) * per_sign / (free_area_m2 * 2.0 * math.pi)


def weighed_anywhere(anywhere: float, anywhere_evidence: float, bank_evidence: float) -> float:
    """Bayes on the two parts of the belief: "anywhere" against the bank (whose weights sum to 1)."""
    a = anywhere * anywhere_evidence
    total = a + (1.0 - anywhere) * bank_evidence
    return a / total if anywhere > 0 and total > 0 else anywhere


def bank_state_mass(states: np.ndarray, weights: np.ndarray, n_states: int) -> np.ndarray:
    """(n_states,) unnormalised mass per (node, heading): each hypothesis's weight shared out over the states of
    its samples (``states``: (H, S), -1 off every state)."""
    dist = np.zeros(n_states)
    for i in range(len(states)):
        s = states[i][states[i] >= 0]
        if len(s):
            dist += weights[i] * np.bincount(s, minlength=n_states) / len(s)
    return dist


def new_hypothesis(pose: np.ndarray, cov: np.ndarray, log_weight: float, lag_keys: int,
                   factors: gtsam.NonlinearFactorGraph | None = None) -> Hypothesis:
    """A fresh smoother with a Gaussian prior on its first key (plus any sighting factors on it)."""
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*pose), gtsam.noiseModel.Gaussian.Covariance(cov)))
    if factors is not None:
        graph.push_back(factors)
    values = gtsam.Values()
    values.insert(0, gtsam.Pose2(*pose))
    stamps = gtsam.FixedLagSmootherKeyTimestampMap()
    stamps.insert((0, 0.0))
    smoother = gtsam.IncrementalFixedLagSmoother(float(lag_keys))
    smoother.update(graph, values, stamps)
    h = Hypothesis(smoother, 0, pose, cov, log_weight)
    read_back(h)
    return h


def read_back(h: Hypothesis) -> None:
    """The hypothesis's key pose and covariance from its smoother's estimate."""
    est = h.smoother.calculateEstimatePose2(h.key)
    h.key_pose = np.array([est.x(), est.y(), est.theta()])
    h.key_cov = np.asarray(h.smoother.marginalCovariance(h.key))
