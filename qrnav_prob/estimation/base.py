"""The one interface every estimator implements, and the logic they share.

The navigator, the ROS node and the experiments only talk to ``Estimator``:
``predict`` (wheel odometry), ``update`` (a QR sighting), ``kidnapped`` /
``released`` (the Create3's lift and put-down), ``set_pose`` (an operator's
initial pose), ``belief`` and ``sign_probabilities`` (which sign a sighting
is: what the navigator acts on). They pick an implementation by name through
``make_estimator('pf' | 'exact' | 'fg', ...)``.

Shared here: input validation (a bad record raises InputError and leaves the
belief untouched), the kidnap state (odometry is not trusted while lifted),
and AMCL's update_min_d / update_min_a: odometry is accumulated and applied
only once the robot has moved or turned enough, or before a sighting; a
sign's payload is fused again only once the robot has moved sighting_min_d
or turned sighting_min_a since (the camera's 15 frames a second of one sign
from one viewpoint are one reading, not fifteen independent ones).
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..errors import InputError
from ..mapmodel import MapModel
from ..payload import parse_payload
from ..records import Belief, OdometryIncrement, Pose2D, Scan, Sighting, SignAssociation, motion_deltas, then_move
from ..settings import Settings, param, section
from .likelihood import SightingModel, SightingModelConfig
from .motion import MotionModelConfig
from .scan_model import ScanModel, ScanModelConfig
from .unseen import UnseenConfig, UnseenModel, UnseenWindow, ViewWindows


class SightingOutcome(enum.Enum):
    USED = "used"
    NOT_A_SIGN = "not a sign"  # garbage payload: never a landmark
    UNKNOWN_SIGN = "no such sign in the map"  # a command no sign in the map carries
    LIFTED = "ignored while lifted"
    REPEATED = "already fused since the robot last moved"  # sighting_min_d / sighting_min_a


@dataclass(frozen=True)
class EstimatorConfig(Settings):
    """Settings every estimator shares."""

    motion: MotionModelConfig = section(MotionModelConfig, "odometry noise the estimators assume")
    sighting: SightingModelConfig = section(SightingModelConfig, "the estimators' camera and reading model")
    unseen: UnseenConfig = section(UnseenConfig, "negative information: the signs the camera did not read")
    scan: ScanModelConfig = section(ScanModelConfig, "the lidar's fit to the map's walls as evidence")
    update_min_d: float = param(0.10, "apply accumulated odometry after this much travel (AMCL: 0.25)", unit="m",
                                lo=0.0)
    update_min_a: float = param(0.10, "... or this much rotation (AMCL: 0.2)", unit="rad", lo=0.0)
    sighting_min_d: float = param(0.25, "fuse a payload again only after this much travel: the frames of one sign "
                                        "from about one viewpoint share their error (AMCL's update_min_d)", unit="m",
                                  lo=0.0)
    sighting_min_a: float = param(0.20, "... or this much rotation (AMCL's update_min_a)", unit="rad", lo=0.0)
    converged_probability: float = param(0.90, "'converged' when the top (node, heading) has this mass", lo=0.0,
                                         hi=1.0, lo_open=True)
    converged_std_m: float = param(1.0, "... and the mode's position std is below this", unit="m", lo=0.0,
                                   lo_open=True)
    kidnap_prior_mass: float = param(0.0, "after a put-down: mass kept near the lift point (0: fully global)",
                                     lo=0.0, hi=1.0, hi_open=True)
    kidnap_prior_sigma_m: float = param(2.0, "spread of that mass", unit="m", lo=0.0, lo_open=True)
    operator_pose_doubt: float = param(0.05, "share of the belief an operator's pose leaves to anywhere else, so "
                                             "that the sightings can overrule a wrong pose", lo=0.0, hi=0.5)
    contradiction_ratio: float = param(3.0, "a sighting the belief explains no better than this many times the "
                                            "misread floor contradicts it", lo=1.0, hi=1e6)
    contradiction_sightings: int = param(2, "contradicting sightings in a row before the belief goes global",
                                         lo=1, hi=50)


class Estimator(ABC):
    """Belief over the robot's pose and its (node, heading) on a map."""

    name = "base"

    def __init__(self, model: MapModel, rng: np.random.Generator, config: EstimatorConfig | None = None):
        self.map = model
        self.rng = rng
        self.config = config or EstimatorConfig()
        self.sensor = SightingModel(model, self.config.sighting)
        self.unseen = UnseenModel(model, self.sensor.half_fov, self.config.unseen)
        self.scan_model = ScanModel(model.free, self.config.scan)
        self.lifted = False
        self.lift_pose: np.ndarray | None = None
        self._pending = (0.0, 0.0, 0.0)  # accumulated (rot1, trans, rot2)-free increment: dx, dy, dyaw in robot frame
        self._pending_moved = (0.0, 0.0)
        self._since_sighting = (0.0, 0.0)  # travel and turn since sightings were last fused
        self._since_scan: tuple[float, float] | None = None  # ... since a scan was last fused (None: never)
        self._fused_here: set[str] = set()  # payloads fused since the robot last moved enough
        self.stats = {"predicts": 0, "updates": 0, "refused": 0, "unknown_payloads": 0, "unseen": 0, "scans": 0}
        self.views = ViewWindows(self.unseen, self._signs_of)
        self.version = 0  # bumped whenever the belief may have changed (callers cache on it)
        self._associations: dict[tuple, tuple[int, SignAssociation]] = {}
        self._evidence: float | None = None  # p(z | belief before z) of the last sighting, where measured
        self._contradicting = 0  # sightings in a row the belief could not explain
        self.contradictions = 0  # times the belief went global because the signs read contradicted it
        self.last_contradiction = ""

    # -- public interface ------------------------------------------------------------
    def predict(self, odom: OdometryIncrement) -> None:
        """Integrate wheel odometry; applied once update_min_d / update_min_a is reached."""
        if not isinstance(odom, OdometryIncrement):
            raise InputError("odometry", f"expected an OdometryIncrement, got {type(odom).__name__}")
        if self.lifted:
            return
        rot1, trans, rot2 = odom.deltas()
        # compose into the pending increment (robot frame of the last applied pose)
        self._pending = then_move(*self._pending, rot1, trans, rot2)
        d, a = self._pending_moved
        self._pending_moved = (d + abs(trans), a + abs(rot1) + abs(rot2))
        d, a = self._since_sighting
        self._since_sighting = (d + abs(trans), a + abs(rot1) + abs(rot2))
        self.views.moved(rot1, trans, rot2)
        if self._since_scan is not None:
            d, a = self._since_scan
            self._since_scan = (d + abs(trans), a + abs(rot1) + abs(rot2))
        if self._since_sighting[0] >= self.config.sighting_min_d or \
                self._since_sighting[1] >= self.config.sighting_min_a:
            self._fused_here.clear()
            self._since_sighting = (0.0, 0.0)
        if self._pending_moved[0] >= self.config.update_min_d or self._pending_moved[1] >= self.config.update_min_a:
            self._flush_motion()

    def update(self, z: Sighting) -> SightingOutcome:
        """Fuse one sighting; a payload that is not a sign, or names no sign here, moves nothing."""
        if not isinstance(z, Sighting):
            raise InputError("sighting", f"expected a Sighting, got {type(z).__name__}")
        if self.lifted:
            return SightingOutcome.LIFTED
        parsed = parse_payload(z.payload)
        if parsed is None:
            self.stats["refused"] += 1
            return SightingOutcome.NOT_A_SIGN
        idx = self.sensor.matching(parsed.command, parsed.sign_id)
        if len(idx) == 0:
            self.stats["unknown_payloads"] += 1
            return SightingOutcome.UNKNOWN_SIGN
        if parsed.text in self._fused_here:
            return SightingOutcome.REPEATED
        self._fused_here.add(parsed.text)
        self._flush_motion()
        was_global = self.is_global
        self._evidence = None
        self._apply_sighting(z, idx)
        if not was_global:
            self._check_contradiction(z, idx)
        self.version += 1
        self.stats["updates"] += 1
        return SightingOutcome.USED

    def camera_frame(self, payloads, turn_rate_rad_s: float) -> bool:
        """One camera frame was read, with these payloads (none, often): negative information (``unseen``).

        Call it for every frame the reader processed, after ``update`` for
        its sightings. Returns True when it closed a window and weighed the
        hypotheses by what they should have read in it.
        """
        if not isinstance(turn_rate_rad_s, (int, float)) or not math.isfinite(turn_rate_rad_s):
            raise InputError("camera frame", f"turn rate {turn_rate_rad_s!r} is not a finite number")
        if self.lifted:
            return False
        window = self.views.frame(payloads, turn_rate_rad_s)
        if window is None:
            return False
        self._flush_motion()
        self._apply_unseen(window)
        self.version += 1
        self.stats["unseen"] += 1
        return True

    def scan_update(self, scan: Scan) -> bool:
        """A lidar scan (robot frame) weighs the belief by its fit to the map's walls (``scan_model``): once per
        ``scan.min_d`` / ``scan.min_a`` of motion (a still robot's scans are one reading), not while global or
        lifted. True when fused."""
        if not isinstance(scan, Scan):
            raise InputError("scan", f"expected a Scan, got {type(scan).__name__}")
        cfg = self.config.scan
        if self.lifted or not cfg.enabled or self.is_global:
            return False
        if self._since_scan is not None and self._since_scan[0] < cfg.min_d and self._since_scan[1] < cfg.min_a:
            return False
        self._flush_motion()
        self._since_scan = (0.0, 0.0)
        if len(scan.points[0]) == 0:
            return False
        self._apply_scan(scan)
        self.version += 1
        self.stats["scans"] += 1
        return True

    def _signs_of(self, text) -> list[int]:
        parsed = parse_payload(text) if isinstance(text, str) else None
        return [] if parsed is None else [int(k) for k in self.sensor.matching(parsed.command, parsed.sign_id)]

    def seen_views(self) -> np.ndarray:
        """(K, 3) the views windows were taken at, relative to the robot now (x ahead, y left, yaw)."""
        return self.views.seen_views()

    def _check_contradiction(self, z: Sighting, idx: np.ndarray) -> None:
        """A sign that cannot be where the belief says (its evidence no better than a misread's), twice in a row:
        the belief was wrong (a wrong operator pose, an unannounced move). It goes global and takes this
        sighting as its first."""
        if self._evidence is None:
            return
        if self._evidence > self.config.contradiction_ratio * self.sensor.floor(z):
            self._contradicting = 0
            return
        self._contradicting += 1
        if self._contradicting < self.config.contradiction_sightings:
            return
        self._contradicting = 0
        self.contradictions += 1
        self.last_contradiction = (f"'{z.payload}' at {z.range_m:.1f} m contradicts the belief "
                                   f"({self.config.contradiction_sightings} sightings it cannot explain): relocalising "
                                   "from the signs")
        self._go_global(None)
        self._apply_sighting(z, idx)

    @property
    def looked_here(self) -> bool:
        """Whether the camera has already read min_frames frames at the current view: looking longer adds
        nothing (no window is taken again before the robot moves)."""
        return self.views.looked_here

    @property
    def is_global(self) -> bool:
        """Whether the belief is uniform (after a put-down, before evidence)."""
        return bool(self.belief().global_uncertainty)

    def kidnapped(self) -> None:
        """The robot is lifted: stop trusting odometry until it is put down."""
        if not self.lifted:
            self.lift_pose = self.belief().mean.copy()
        self.lifted = True
        self.version += 1
        self._pending = (0.0, 0.0, 0.0)
        self._pending_moved = (0.0, 0.0)
        self._forget_view()

    def released(self) -> None:
        """Put down somewhere: the belief becomes global (never a reset to the old node)."""
        self.lifted = False
        self._fused_here.clear()
        self._pending = (0.0, 0.0, 0.0)
        self._pending_moved = (0.0, 0.0)
        self._go_global(self.lift_pose if self.config.kidnap_prior_mass > 0 else None)
        self._forget_view()
        self.version += 1

    def reset_global(self) -> None:
        """Forget everything: uniform over free space and headings."""
        self._go_global(None)
        self.version += 1

    def set_pose(self, pose: Pose2D, covariance: np.ndarray) -> None:
        """An operator's initial pose (initialpose), as evidence: a Gaussian prior with a share of doubt.

        ``operator_pose_doubt`` of the belief stays anywhere in free space, and
        sightings that contradict the pose send the belief global: a wrong
        pose is overruled by what the camera reads.
        """
        cov = checked_pose_prior(self.map, pose, covariance)
        self._pending = (0.0, 0.0, 0.0)
        self._fused_here.clear()  # a new prior: what was seen may be fused into it
        self._contradicting = 0
        self._forget_view()
        self._set_gaussian(pose.as_array(), cov)
        self.version += 1

    @abstractmethod
    def belief(self) -> Belief: ...

    @abstractmethod
    def weighted_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) poses and (N,) weights summing to 1 that represent the belief (empty while it is global)."""

    def sign_probabilities(self, z: Sighting) -> SignAssociation:
        """Which map sign this sighting is: P(sign k), and P(sign k, read from within k's node radius).

        The navigator acts on this rather than on the (node, heading) label: the
        sign read decides the transition (its side gives the heading), and a
        robot turning at a node has a split heading label but no doubt about
        which sign it faces. Call it after ``update(z)``: with posterior weights
        w_i, P(k) = sum_i w_i L_k(x_i) / (floor + sum_j L_j(x_i)); the rest of
        the mass is a misread. The same payload seen again at about the same
        range and bearing before the belief changed (a repeat the estimator
        does not fuse either) gets the same answer.
        """
        parsed = parse_payload(z.payload) if isinstance(z, Sighting) else None
        if parsed is None or self.lifted:
            return SignAssociation()
        key = (parsed.text, round(z.range_m / 0.25), round(z.bearing_rad / 0.1))
        cached = self._associations.get(key)
        if cached is not None and cached[0] == self.version:
            return cached[1]
        if len(self._associations) > 64:
            self._associations.clear()
        found = self._associate(z, parsed)
        self._associations[key] = (self.version, found)
        return found

    def _associate(self, z: Sighting, parsed) -> SignAssociation:
        idx = self.sensor.matching(parsed.command, parsed.sign_id)
        poses, w = self.weighted_poses()
        if len(idx) == 0 or len(poses) == 0:
            return SignAssociation()
        centres = np.array([self.map.nodes[self.map.signs[k].node].centre for k in idx], float)
        p, p_near = self.sensor.responsibilities(poses, w, z, idx, centres, self.map.node_radius_m)
        keep = np.nonzero(p > 0)[0]
        return SignAssociation({int(idx[j]): float(p[j]) for j in keep}, {int(idx[j]): float(p_near[j]) for j in keep})

    # -- for subclasses ------------------------------------------------------------------
    def _forget_view(self) -> None:
        self.views.forget()

    def _flush_motion(self) -> None:
        if self._pending_moved == (0.0, 0.0):
            return
        rot1, trans, rot2 = motion_deltas(*self._pending)
        self._pending = (0.0, 0.0, 0.0)
        self._pending_moved = (0.0, 0.0)
        self.views.applied()
        self._apply_motion(rot1, trans, rot2)
        self.version += 1
        self.stats["predicts"] += 1

    @abstractmethod
    def _apply_motion(self, rot1: float, trans: float, rot2: float) -> None: ...

    @abstractmethod
    def _apply_sighting(self, z: Sighting, idx: np.ndarray) -> None: ...

    @abstractmethod
    def _apply_scan(self, scan: Scan) -> None:
        """Weigh the belief by the scan (``scan_model.log_likelihood`` at each hypothesis)."""

    @abstractmethod
    def _apply_unseen(self, window: UnseenWindow) -> None:
        """Weigh the belief by the window's silence (``unseen.log_factor`` at each hypothesis)."""

    @abstractmethod
    def _go_global(self, lift_pose: np.ndarray | None) -> None: ...

    @abstractmethod
    def _set_gaussian(self, mean: np.ndarray, cov: np.ndarray) -> None: ...

    # -- helpers ---------------------------------------------------------------------------
    def prior_density(self, poses: np.ndarray, lift_pose: np.ndarray | None) -> np.ndarray:
        """Density of the put-down prior: uniform over free space and heading, plus mass near the lift."""
        free = self.map.free.contains(poses[:, 0], poses[:, 1])
        dens = np.full(len(poses), 1.0 / (self.map.free.area_m2 * 2 * math.pi))
        m = self.config.kidnap_prior_mass if lift_pose is not None else 0.0
        if m > 0:
            s = self.config.kidnap_prior_sigma_m
            d2 = (poses[:, 0] - lift_pose[0]) ** 2 + (poses[:, 1] - lift_pose[1]) ** 2
            dens = (1 - m) * dens + m * np.exp(-0.5 * d2 / s**2) / (2 * math.pi * s**2) / (2 * math.pi)
        return np.where(free, dens, 0.0)

    def _belief_from(self, dist: np.ndarray, mean: np.ndarray, cov: np.ndarray, ess: float,
                     global_uncertainty: bool) -> Belief:
        best = int(np.argmax(dist))
        node, heading = self.map.state_name(best)
        p = float(dist[best])
        pos_std = math.sqrt(max(cov[0, 0], cov[1, 1], 0.0))
        converged = p >= self.config.converged_probability and pos_std <= self.config.converged_std_m
        return Belief(node, heading.name, p, dist, list(self.map.state_names), mean, cov, ess,
                      bool(converged and not self.lifted), global_uncertainty)


def checked_pose_prior(model: MapModel, pose: Pose2D, covariance) -> np.ndarray:
    """The covariance of an operator's pose as a (3, 3) array; InputError when the pose or it is unusable."""
    if not isinstance(pose, Pose2D):
        raise InputError("initial pose", f"expected a Pose2D, got {type(pose).__name__}")
    if not model.free.contains_point(pose.x, pose.y):
        raise InputError("initial pose", f"({pose.x:.2f}, {pose.y:.2f}) is not in the map's free space")
    cov = np.asarray(covariance, float)
    if cov.shape != (3, 3) or not np.all(np.isfinite(cov)) or np.any(np.linalg.eigvalsh(cov) < -1e-12):
        raise InputError("initial pose", "covariance must be a finite, positive semi-definite 3x3 matrix")
    if np.max(np.diag(cov)) > 1e6:
        raise InputError("initial pose", "covariance too wide to be a pose (variance over 1e6)")
    return cov


def weighted_pose_stats(poses: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean (circular in yaw) and covariance of (N, 3) float poses (compiled:
    ``kernels.state_pose_moments``)."""
    p = np.asarray(poses, float)
    mean, cov, _ = kernels.state_pose_moments(p[:, 0], p[:, 1], p[:, 2], np.asarray(w, float), _NO_STATES, -1)
    return mean, cov


_NO_STATES = np.zeros(0, np.int64)
