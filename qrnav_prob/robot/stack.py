"""The robot stack: estimator, navigator and executor, driven by timestamped sensor events.

What the robot runs, whoever feeds it: the ROS navigator node turns
messages into these calls and the returned commands into messages; the
simulator calls them from its world. Events: ``odometry`` (the wheel
odometry pose), ``frame`` (one camera frame's sightings, an empty list
included), ``scan``, ``kidnap``, ``initial_pose``, ``remote_result`` (Nav2's
verdict); ``tick`` returns the motion command for now. Bad input never
reaches the belief: each event validates and returns a warning line instead
of raising. The CPU each stage takes is accumulated in ``cpu_s`` (for the stages in ``timed_stages``: a
CPU clock read costs ~3 us here, and the simulator, which needs one stage's, would pay ~3% of a trial).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..estimation.base import Estimator
from ..estimation.unseen import UnseenModel
from ..navigation.discovery import discovery_sequence
from ..navigation.evidence import EvidencePolicy
from ..navigation.executor import STOP, Command, Executor, ExecutorConfig
from ..records import Belief, OdometryIncrement, Pose2D, Scan, Sighting, SignAssociation

RECENT_SIGHTING_S = 1.0  # a reading this fresh is read again under an operator's initial pose
STAGES = ("estimator_predict", "estimator_update", "navigator", "executor")


def policy_view(model, estimator: Estimator, evidence) -> UnseenModel:
    """What the evidence policy predicts the camera reads: the estimators' confident view, or the wider one
    ``evidence.view_range_m`` names (a look holds still for many frames: a sign read in half of them is read)."""
    if evidence.view_range_m <= 0:
        return estimator.unseen
    cfg = dataclasses.replace(estimator.unseen.cfg, range_m=evidence.view_range_m,
                              min_range_m=min(evidence.view_min_range_m, evidence.view_range_m))
    return estimator.unseen if cfg == estimator.unseen.cfg else UnseenModel(model, estimator.sensor.half_fov, cfg)


@dataclass
class FrameResult:
    """What one frame did: per sighting, the estimator's outcome and sign association (for the belief topic)."""

    outcomes: list = field(default_factory=list)
    associations: list[SignAssociation] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


class RobotStack:
    def __init__(self, model, estimator: Estimator, navigator, executor: Executor | None = None,
                 timed_stages: tuple[str, ...] = STAGES):
        if not set(timed_stages) <= set(STAGES):
            raise ValueError(f"timed_stages {timed_stages}: each one of {STAGES}")
        self.map = model
        self.estimator = estimator
        self.navigator = navigator
        self.executor = executor or Executor(ExecutorConfig())
        self.odom: Pose2D | None = None  # the latest wheel odometry pose (odometry frame)
        self.turn_rate = 0.0  # rad/s, from the last two odometry poses (the camera's blur)
        self._odom_t: float | None = None
        self.scan_: Scan | None = None
        self.last_frame_t: float | None = None
        self._recent: tuple[float, list[Sighting]] = (-math.inf, [])
        self._belief: tuple[int, Belief] | None = None
        self.started = False
        self.discoveries = 0  # discovery routines started (the ROS node announces each on `discovery`)
        self.cpu_s = dict.fromkeys(STAGES, 0.0)
        self.calls = dict.fromkeys(STAGES, 0)
        self.timed_stages = frozenset(timed_stages)
        if hasattr(navigator, "use_evidence"):  # the active policy decides on the estimator's hypotheses
            unseen = policy_view(model, estimator, navigator.config.evidence)
            navigator.use_evidence(EvidencePolicy(model, unseen, unseen.cfg.detect_probability,
                                                  navigator.config.evidence, navigator.config.read_distance_m,
                                                  self.executor.lane_half_width_m),
                                   self._hypotheses)

    def _hypotheses(self):
        poses, weights = self.estimator.weighted_poses()
        return poses, weights, self.scan_, self.estimator.looked_here, self.estimator.seen_views()
    # -- the belief -------------------------------------------------------------------------------------
    def belief(self) -> Belief:
        """The estimator's belief, computed once per change of it."""
        v = self.estimator.version
        if self._belief is None or self._belief[0] != v:
            self._belief = (v, self.estimator.belief())
        return self._belief[1]

    def _timed(self, stage: str, fn, *args):
        self.calls[stage] += 1
        if stage not in self.timed_stages:
            return fn(*args)
        c0 = time.process_time()
        try:
            return fn(*args)
        finally:
            self.cpu_s[stage] += time.process_time() - c0

    # -- events ----------------------------------------------------------------------------------------
    def start(self, t: float) -> None:
        """Start the mission (the navigator looks around first)."""
        self.started = True
        self._set_plan(t, self._timed("navigator", self.navigator.start, t, self.belief()))

    def odometry(self, t: float, pose: Pose2D) -> str | None:
        """A wheel odometry pose at time t; returns a warning when it is refused (the belief is left alone)."""
        previous, t_previous = self.odom, self._odom_t
        if previous is not None:
            try:
                inc = OdometryIncrement(previous, pose, t_previous, t)
                self._timed("estimator_predict", self.estimator.predict, inc)
                if t > t_previous:
                    self.turn_rate = math.remainder(pose.yaw - previous.yaw, math.tau) / (t - t_previous)
            except InputError as exc:
                if "backwards" in exc.what or "absurd" in exc.what:
                    self.odom = self._odom_t = None  # restart the increments from the next good message
                return f"odom: {exc.what}; message dropped"
        self.odom, self._odom_t = pose, t
        return None

    def frame(self, t: float, sightings: list[Sighting], payloads: list[str] | None = None) -> FrameResult:
        """One camera frame's sightings (an empty list is a frame with nothing read).

        ``payloads``: every text the reader decoded in the frame, with a pose or
        not (default: the sightings'); a sign decoded without a pose is still no
        evidence that it was missed.
        """
        self.last_frame_t = t
        out = FrameResult()
        if sightings:
            self._recent = (t, list(sightings))
        for z in sightings:
            self._fuse(t, z, out)
        try:  # what the frame did not show: negative information
            read = [z.payload for z in sightings] if payloads is None else payloads
            self._timed("estimator_update", self.estimator.camera_frame, read, self.turn_rate)
        except (ArithmeticError, ValueError, RuntimeError) as exc:
            out.warnings.append(f"sightings: the estimator could not weigh an empty view "
                                f"({type(exc).__name__}: {exc}); skipped")
        return out

    def _fuse(self, t: float, z: Sighting, out: FrameResult) -> None:
        try:
            outcome = self._timed("estimator_update", self.estimator.update, z)
            signs = self._timed("estimator_update", self.estimator.sign_probabilities, z)
        except InputError as exc:
            out.warnings.append(f"sightings: {exc}; dropped")
            return
        except (ArithmeticError, ValueError, RuntimeError) as exc:  # an estimator's fault must not stop the robot
            out.warnings.append(f"sightings: the estimator could not fuse '{z.payload}' "
                                f"({type(exc).__name__}: {exc}); dropped")
            return
        out.outcomes.append(outcome)
        out.associations.append(signs)
        if self.started:
            plan = self._timed("navigator", self.navigator.on_sighting, t, z, self.belief(), signs)
            if plan is not None:
                self._set_plan(t, plan)

    def scan(self, scan: Scan) -> str | None:
        """A lidar scan (base_link): the executor's and the policy's view of the walls, and evidence for the
        belief; returns a warning when it is refused or the estimator could not weigh it (the belief is left
        alone)."""
        if not isinstance(scan, Scan):
            return f"scan: expected a Scan, got {type(scan).__name__}; dropped"
        self.scan_ = scan
        try:
            self._timed("estimator_update", self.estimator.scan_update, scan)
        except (ArithmeticError, ValueError, RuntimeError) as exc:
            return f"scan: the estimator could not weigh it ({type(exc).__name__}: {exc}); skipped"
        return None

    def kidnap(self, t: float, lifted: bool) -> None:
        """The base's kidnap status: lifted (odometry no longer trusted) or put down (the belief goes global)."""
        if lifted and not self.estimator.lifted:
            self.estimator.kidnapped()
            self._set_plan(t, self.navigator.on_kidnapped(t))
        elif not lifted and self.estimator.lifted:
            self.estimator.released()
            self.odom = self._odom_t = None
            self.turn_rate = 0.0
            if self.started:
                self._set_plan(t, self.navigator.on_released(t, self.belief()))

    def initial_pose(self, t: float, pose: Pose2D, covariance: np.ndarray) -> str | None:
        """An operator's pose, as a prior; the last second's sightings are read again under it."""
        try:
            self.estimator.set_pose(pose, covariance)
        except InputError as exc:
            return f"initialpose: {exc.what}; ignored"
        stamp, records = self._recent
        if t - stamp <= RECENT_SIGHTING_S:  # the camera reads a sign once and does not repeat it for 15 s
            out = FrameResult()
            for z in records:
                self._fuse(t, z, out)
        return None

    def remote_result(self, succeeded: bool) -> None:
        """Nav2's verdict on the goal or behaviour the executor asked for."""
        self.executor.remote_result(succeeded)

    # -- the tick ---------------------------------------------------------------------------------------
    def tick(self, t: float) -> Command:
        """The motion command for now; the navigator hears when a plan ends or fails."""
        if not self.started or self.navigator.finished:
            return STOP
        status = self.executor.status
        if status in ("done", "failed"):
            b = self.belief()
            fn = self.navigator.on_done if status == "done" else self.navigator.on_goal_failed
            plan = self._timed("navigator", fn, t, b)
            self._set_plan(t, plan or [])
            if not plan and not self.navigator.finished:
                self.executor.status = "done"  # nothing to do: ask again next tick
        plan = self._timed("navigator", self.navigator.on_tick, t, self.belief())
        if plan is not None:
            self._set_plan(t, plan)
        if self.navigator.finished:
            return STOP
        b = self.belief()
        return self._timed("executor", self.executor.step, t, self.odom, b.mean, self.scan_)

    def _set_plan(self, t: float, plan) -> None:
        plan = list(plan or [])
        if plan and plan == discovery_sequence():
            self.discoveries += 1
        self.executor.set_plan(plan, t)
