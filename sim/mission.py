"""One trial: a mission with its kidnaps, run through the robot stack the ROS node runs.

The world steps at its dt; the stack gets the wheel odometry pose every step,
camera frames at the camera's decode rate, lidar scans at the scan rate and
the kidnap status when the base would report it, and returns the motion
command each tick, exactly as on the robot. The scorer compares what the
navigator did with the truth. Lifts come at a share of the route still to
drive (so every trial that runs its course is kidnapped at least once); a
trial that ends before a planned lift is counted apart, never as a recovery.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from qrnav_prob.estimation import make_estimator
from qrnav_prob.estimation.dead_reckoning import DeadReckoning
from qrnav_prob.mapmodel import MapModel
from qrnav_prob.navigation.baseline import BaselineNavigator
from qrnav_prob.navigation.executor import Executor
from qrnav_prob.navigation.navigator import Navigator
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.records import Pose2D
from qrnav_prob.robot.stack import RobotStack

from .camera import make_camera
from .replay import Recorder
from .scenario import Scenario, TrialPlan
from .scorer import Scorer, oracle_route, sign_outcome, true_state
from .world import SimWorld, placed_signs

TIMING_KEYS = ("cpu_s", "update_cpu_ms", "policy_decision_ms_median", "policy_decision_ms_max")  # vary run to run
RELOCALISED_HOLD_S = 10.0  # the exact shadow is relocalised once it has named the truth this long
TICK_S = 0.5  # scoring and recording interval


def untimed(row: dict) -> dict:
    """A trial row without its timing fields: what depends only on (seed, cell, trial index)."""
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}


@dataclass
class TrialResult:
    map: str
    trial: int
    seed: int
    navigator: str
    estimator: str
    start: str
    camera: str
    camera_profile: str
    odometry: str
    filter_odometry: str
    kidnaps_planned: int
    policy: str = ""
    kidnaps: int = 0
    kidnapped: bool = False
    outcome: str = ""
    success: bool = False
    end_node: str | None = None
    oracle_node: str | None = None
    collisions: int = 0
    distance_m: float = 0.0
    sim_time_s: float = 0.0
    cpu_s: float = 0.0
    update_cpu_ms: float = 0.0
    tracking_rmse_m: float | None = None
    exact_relocalise_s: float | None = None
    policy_decisions: int = 0
    policy_decision_ms_median: float | None = None
    policy_decision_ms_max: float | None = None
    score: dict = field(default_factory=dict)
    trajectory: list = field(default_factory=list, repr=False)
    particles_at: dict = field(default_factory=dict, repr=False)
    replay: dict | None = field(default=None, repr=False)

    def row(self) -> dict:
        d = asdict(self)
        d.pop("trajectory")
        d.pop("particles_at")
        d.pop("replay")
        d.update(d.pop("score"))
        return d


def _stack(model: MapModel, scenario: Scenario, plan: TrialPlan, navigator: str, start_pose):
    robot = scenario.robot
    if navigator == "baseline":
        est = DeadReckoning(model, np.random.default_rng([plan.seed, 2]), start=Pose2D(*start_pose))
        nav = BaselineNavigator(model, start_pose, plan.start[1], est)
    else:
        est = robot.make_estimator(model, np.random.default_rng([plan.seed, 2]))
        nav = Navigator(model, robot.navigator_config())
    return RobotStack(model, est, nav, Executor(robot.executor), timed_stages=("estimator_update",))  # (the row's)


def run_trial(model: MapModel, scenario: Scenario, plan: TrialPlan, navigator: str = "ours", record: bool = False,
              verbose=None, exact_shadow: bool = False, exact_cell_m: float = 0.1) -> TrialResult:
    """One trial's result; ``record`` keeps its trajectory and a replay (``replay.Recorder``) in it."""
    return _Trial(model, scenario, plan, navigator, record, verbose, exact_shadow, exact_cell_m).run()


class _Trial:
    """A trial's world, robot stack, scorer and the optional shadow (exact filter) and recorder, stepped."""

    def __init__(self, model, scenario, plan, navigator, record, verbose, exact_shadow, exact_cell_m):
        node, heading = plan.start
        self.model, self.scenario, self.plan, self.verbose = model, scenario, plan, verbose
        self.start_pose = (*model.approach_point(node, heading), model.heading_yaw(heading))
        self.world = SimWorld(model, scenario.world, np.random.default_rng([plan.seed, 1]), self.start_pose)
        profile = load_camera_profile(scenario.world.camera_profile)
        signs_as_placed = placed_signs(model, scenario.world, np.random.default_rng([plan.seed, 5]))
        self.camera = make_camera(scenario.world.camera, signs_as_placed, profile, scenario.robot.camera.sign_size_m)
        self.camera_rng = np.random.default_rng([plan.seed, 4])
        self.camera_dt = 1.0 / (scenario.robot.camera.process_hz or profile.process_hz)
        self.stack = _stack(model, scenario, plan, navigator, self.start_pose)
        self.scorer = Scorer(model, scenario.robot.navigator.confidence_threshold)
        self.shadow = make_estimator("exact", model, np.random.default_rng([plan.seed, 3]),
                                     scenario.robot.estimator_config(), cell_m=exact_cell_m) if exact_shadow else None
        self.res = TrialResult(model.name, plan.index, plan.seed, navigator, self.stack.estimator.name,
                               f"{node}/{heading.name}", scenario.world.camera, profile.name, scenario.world.odometry,
                               scenario.robot.odometry_profile, len(plan.kidnaps),
                               scenario.robot.navigator.policy if navigator == "ours" else "original")
        self.recorder = Recorder() if record else None
        self.kidnap = _KidnapSchedule(plan, oracle_route(model, self.start_pose)[1])
        self.tracking_err: list[float] = []
        self.shadow_since: float | None = None
        self._log_seen = 0

    def say(self, msg: str) -> None:
        if self.verbose:
            self.verbose(f"[{self.world.t:7.1f} s] {msg}")

    def run(self) -> TrialResult:
        world, stack = self.world, self.stack
        cpu0 = time.process_time()
        stack.odometry(0.0, Pose2D(*world.odom.pose))
        stack.start(0.0)
        next_frame = next_tick = 0.0
        while world.t < self.scenario.max_time_s and not stack.navigator.finished:
            self._kidnap_event(self.kidnap.step(world))
            cmd = stack.tick(world.t)
            inc = world.step(cmd.v, cmd.w)
            if inc is not None:
                stack.odometry(world.t, inc.current)
                if self.shadow and self.res.kidnaps:
                    self.shadow.predict(inc)
            if not world.lifted and world.t + 1e-9 >= next_frame:
                next_frame = world.t + self.camera_dt
                self._frame()
            if world.scan_due():
                stack.scan(world.scan())
            self.scorer.navigator(stack.navigator, world.t, world.pose, world.distance_m)
            if world.t >= next_tick:
                next_tick = world.t + TICK_S
                self._tick()
            if self.verbose:
                for t_msg, msg in stack.navigator.log[self._log_seen:]:
                    self.verbose(f"[{t_msg:7.1f} s] {msg}")
                self._log_seen = len(stack.navigator.log)
        res = _finish(self.res, self.model, world, stack, self.scorer, self.scenario, self.tracking_err,
                      self.start_pose, cpu0)
        if self.recorder is not None:
            res.replay = self.recorder.finish(stack.navigator, res)
        return res

    def _kidnap_event(self, event: str | None) -> None:
        world, stack, shadow, res = self.world, self.stack, self.shadow, self.res
        if event == "lift":
            if self.plan.announced:
                stack.kidnap(world.t, True)
                if shadow:
                    shadow.kidnapped()
            self.say(f"kidnapped (true pose {np.round(world.pose, 2).tolist()})")
            if self.recorder is not None:
                res.particles_at["kidnap"] = _particles(stack.estimator)
        elif event == "put_down":
            rec = self.scorer.put_down(world.t, world.pose, world.distance_m)
            self.kidnap.route_m = rec.route_m
            res.kidnaps += 1
            if self.plan.announced:
                stack.kidnap(world.t, False)
                if shadow:
                    shadow.released()
            self.shadow_since = None
            self.say(f"put down at {np.round(world.pose, 2).tolist()}; the signs from here lead to {rec.oracle_node}")

    def _frame(self) -> None:
        world, stack = self.world, self.stack
        readings = self.camera.read(world.pose, world.angular_speed, world.discs(), self.camera_rng, world.t)
        frame = stack.frame(world.t, [r.sighting for r in readings])
        self.scorer.frame(world.t, readings)
        for r, signs in zip(readings, frame.associations, strict=False):
            if signs.probability:
                self.scorer.association(signs, r.sign, lambda s: sign_outcome(self.model, s))
        if self.shadow and self.res.kidnaps:
            for r in readings:
                self.shadow.update(r.sighting)
            self.shadow.camera_frame([r.sighting.payload for r in readings], stack.turn_rate)
        if self.recorder is not None and readings:
            self.recorder.sightings(world.t, readings)

    def _tick(self) -> None:
        world, stack, scorer, res = self.world, self.stack, self.scorer, self.res
        b = stack.belief()
        scorer.tick(b, world.pose, world.lifted)
        truth = true_state(self.model, world.pose)
        right = truth is not None and (b.node, b.heading) == (truth[0], truth[1].name)
        if right and b.probability >= scorer.threshold and not world.lifted:
            self.tracking_err.append(math.hypot(b.mean[0] - world.pose[0], b.mean[1] - world.pose[1]))
        if self.shadow and res.kidnaps and res.exact_relocalise_s is None:
            sb = self.shadow.belief()
            ok = truth is not None and (sb.node, sb.heading) == (truth[0], truth[1].name) and \
                sb.probability >= scorer.threshold
            self.shadow_since = (self.shadow_since or world.t) if ok else None
            if ok and world.t - self.shadow_since >= RELOCALISED_HOLD_S:
                res.exact_relocalise_s = round(self.shadow_since - scorer.put_downs[0].t, 2)
        if self.recorder is not None:
            res.trajectory.append((world.t, *world.pose, *b.mean, self.kidnap.phase))
            self.recorder.tick(world.t, world.pose, b, self.kidnap.phase, stack.estimator)
            if scorer.put_downs and scorer.put_downs[-1].relocalise_s is not None and \
                    "relocalised" not in res.particles_at:
                res.particles_at["relocalised"] = _particles(stack.estimator)


class _KidnapSchedule:
    """When the plan's lifts and put-downs come: after its share of the route still to drive (or at a time)."""

    def __init__(self, plan: TrialPlan, route_m: float):
        self.plan = plan
        self.route_m = route_m
        self.next = 0
        self.phase = "before"
        self.segment_start = 0.0
        self.until = 0.0

    def step(self, world: SimWorld) -> str | None:
        plan = self.plan
        if self.phase == "lifted":
            if world.t >= self.until:
                world.put_down(plan.kidnaps[self.next].pose)
                self.next += 1
                self.phase = "after"
                self.segment_start = world.distance_m
                return "put_down"
            return None
        if self.next >= len(plan.kidnaps):
            return None
        ev = plan.kidnaps[self.next]
        if plan.at_s >= 0 and self.next == 0:
            due = world.t >= plan.at_s
        else:
            due = self.route_m >= 2.0 and world.distance_m - self.segment_start >= ev.share * self.route_m
        if not due:
            return None
        world.lift()
        self.phase, self.until = "lifted", world.t + ev.duration_s
        return "lift"


def _finish(res, model, world, stack, scorer, scenario, tracking_err, start_pose, cpu0) -> TrialResult:
    nav = stack.navigator
    res.sim_time_s = round(world.t, 2)
    res.cpu_s = round(time.process_time() - cpu0, 3)
    res.collisions = world.collisions
    res.distance_m = round(world.distance_m, 2)
    calls = stack.calls["estimator_update"]
    res.update_cpu_ms = round(1e3 * stack.cpu_s["estimator_update"] / calls, 4) if calls else 0.0
    choices = [c.cpu_ms for _, c in getattr(nav, "policy_choices", [])]
    res.policy_decisions = len(choices)
    if choices:
        res.policy_decision_ms_median = round(float(np.median(choices)), 3)
        res.policy_decision_ms_max = round(float(np.max(choices)), 3)
    res.tracking_rmse_m = round(float(np.sqrt(np.mean(np.square(tracking_err)))), 4) if tracking_err else None
    truth = true_state(model, world.pose)
    res.end_node = truth[0] if truth else None
    res.oracle_node = scorer.put_downs[-1].oracle_node if scorer.put_downs else oracle_route(model, start_pose)[0]
    res.kidnapped = res.kidnaps > 0
    stopped = nav.state.name == "STOPPED" and "STOP" in nav.stop_reason and scorer.stop is not None
    res.score = scorer.row()
    res.success = scorer.success(stopped, world.pose)
    res.outcome = ("success" if res.success else "wrong transition" if scorer.wrong_transitions else
                   "stopped at wrong place" if stopped else nav.stop_reason or
                   ("timeout" if world.t >= scenario.max_time_s else nav.state.name.lower()))
    return res


def _particles(est) -> np.ndarray | None:
    poses, _ = est.weighted_poses()
    return None if len(poses) == 0 else poses[:: max(1, len(poses) // 500)].copy()


def with_estimator(scenario: Scenario, kind: str, policy: str | None = None) -> Scenario:
    """The scenario with the robot's estimator set to ``kind`` (and its navigator's evidence policy)."""
    robot = scenario.robot
    navigator = robot.navigator if policy is None else dataclasses.replace(robot.navigator, policy=policy)
    return dataclasses.replace(scenario, robot=dataclasses.replace(
        robot, estimator=dataclasses.replace(robot.estimator, kind=kind), navigator=navigator))
