"""One trial: a mission with a kidnap, run for our navigator (and the same world for the baseline).

The loop ties the world, an estimator, a navigator and the goal executor; the
executor drives on the belief, the metrics are taken against the truth.
Kidnap: the robot is lifted at ``lift_time_s`` (or per metre travelled),
held for ``lift_duration_s``, and put down at ``put_down``; announced
(KidnapStatus) or silent.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from qrnav_prob.estimation import DEFAULT_ESTIMATOR, Pose2D, SightingOutcome, make_estimator
from qrnav_prob.estimation.dead_reckoning import DeadReckoning
from qrnav_prob.headings import Command, Heading
from qrnav_prob.mapmodel import MapModel
from qrnav_prob.navigation.baseline import BaselineNavigator
from qrnav_prob.navigation.navigator import Navigator, NavigatorConfig

from .executor import GoalExecutor
from .world import SimWorld, WorldConfig

RELOCALISED_HOLD_S = 10.0


@dataclass(frozen=True)
class KidnapPlan:
    lift_time_s: float
    lift_duration_s: float
    put_down: tuple[float, float, float]
    announced: bool = True


@dataclass
class TrialResult:
    map: str
    seed: int
    navigator: str
    estimator: str
    start: str
    kidnap_time_s: float | None
    put_down: list | None
    announced: bool
    kidnapped: bool = False
    outcome: str = ""
    success: bool = False
    end_node: str | None = None
    oracle_node: str | None = None
    relocalise_s: float | None = None
    relocalise_m: float | None = None
    exact_relocalise_s: float | None = None
    sightings: int = 0
    sightings_after_put_down: int = 0
    transitions: int = 0
    wrong_transitions: int = 0
    collisions: int = 0
    sim_time_s: float = 0.0
    cpu_s: float = 0.0
    update_ms_median: float = 0.0
    update_cpu_ms_median: float = 0.0
    tracking_rmse_m: float | None = None
    trajectory: list = field(default_factory=list, repr=False)
    particles_at: dict = field(default_factory=dict, repr=False)

    def row(self) -> dict:
        d = asdict(self)
        d.pop("trajectory")
        d.pop("particles_at")
        return d


def oracle_end(model: MapModel, pose) -> str:
    """Where following the signs correctly from this true pose ends."""
    s = int(model.state_index(*np.asarray(pose, float)[:, None])[0])
    if s < 0:
        return model.stop_node
    node, heading = model.state_name(s)
    for _ in range(4 * len(model.nodes)):
        side = model.arrival_sides[heading]
        sign = next((g for g in model.signs if g.node == node and g.side == side), None)
        if sign is None:
            return model.stop_node
        if sign.command == Command.STOP:
            return node
        nxt = model.next_state(node, heading, sign.command)
        if nxt is None:
            return node
        node, heading = nxt
    return node


def run_trial(model: MapModel, seed: int, start: tuple[str, Heading], kidnap: KidnapPlan | None,
              navigator: str = "ours", estimator: str = DEFAULT_ESTIMATOR, world_cfg: WorldConfig = WorldConfig(),
              nav_cfg: NavigatorConfig = NavigatorConfig(), max_time_s: float = 900.0, exact_shadow: bool = False,
              record: bool = False, n_particles: int = 2000, verbose=None, exact_cell_m: float = 0.1) -> TrialResult:
    node, heading = start
    x, y = model.approach_point(node, heading)
    start_pose = (x, y, model.heading_yaw(heading))
    world = SimWorld(model, world_cfg, np.random.default_rng([seed, 1]), start_pose)
    if navigator == "baseline":
        est = DeadReckoning(model, np.random.default_rng([seed, 2]), start=Pose2D(*start_pose))
        nav = BaselineNavigator(model, start_pose, heading, est)
    else:
        opts = {"n_particles": n_particles} if estimator == "pf" else {}
        est = make_estimator(estimator, model, np.random.default_rng([seed, 2]), **opts)
        nav = Navigator(model, nav_cfg)
    shadow = make_estimator("exact", model, np.random.default_rng([seed, 3]), cell_m=exact_cell_m) if exact_shadow \
        else None
    exe = GoalExecutor(world)
    res = TrialResult(model.name, seed, navigator, est.name, f"{node}/{heading.name}",
                      kidnap.lift_time_s if kidnap else None, list(kidnap.put_down) if kidnap else None,
                      kidnap.announced if kidnap else False)
    cpu0 = time.process_time()
    update_ms: list[float] = []
    update_cpu_ms: list[float] = []
    cache = {"key": None, "belief": None}

    def belief():
        key = est.version
        if key != cache["key"]:
            cache["key"], cache["belief"] = key, est.belief()
        return cache["belief"]

    def say(msg):
        if verbose:
            verbose(f"[{world.t:7.1f} s] {msg}")

    exe.set_plan(nav.start(world.t, belief()))
    phase = "before"  # before -> lifted -> after
    put_down_t = put_down_dist = None
    reloc_candidate = exact_candidate = None
    next_tick = 0.0
    tracking_err: list[float] = []
    log_seen = 0
    while world.t < max_time_s and not nav.finished:
        # kidnap schedule
        if kidnap and phase == "before" and world.t >= kidnap.lift_time_s:
            phase = "lifted"
            res.kidnapped = True
            world.lift()
            exe.cancel()
            if kidnap.announced:
                est.kidnapped()
                nav.on_kidnapped(world.t)
                if shadow:
                    shadow.kidnapped()
            say(f"kidnapped (true pose {np.round(world.pose, 2).tolist()})")
            if record:
                res.particles_at["kidnap"] = _particles(est)
        if phase == "lifted" and world.t >= kidnap.lift_time_s + kidnap.lift_duration_s:
            phase = "after"
            world.put_down(kidnap.put_down)
            put_down_t, put_down_dist = world.t, world.distance_m
            res.oracle_node = oracle_end(model, world.pose)
            if kidnap.announced:
                est.released()
                if shadow:
                    shadow.released()
                exe.set_plan(nav.on_released(world.t, belief()))
            say(f"put down at {np.round(world.pose, 2).tolist()}; the signs from here lead to {res.oracle_node}")
        # drive
        v, w = exe.step(belief().mean)
        inc = world.step(v, w)
        if inc is not None:
            est.predict(inc)
            if shadow and phase == "after":
                shadow.predict(inc)
        if world.camera_due():
            for z in world.sightings():
                res.sightings += 1
                res.sightings_after_put_down += phase == "after"
                t0, c0 = time.perf_counter(), time.process_time()
                if est.update(z) is SightingOutcome.USED:  # time the updates that fuse something
                    update_ms.append((time.perf_counter() - t0) * 1e3)
                    update_cpu_ms.append((time.process_time() - c0) * 1e3)
                if shadow and phase == "after" and exact_candidate is None:
                    shadow.update(z)
                n_before = len(nav.transitions)
                plan = nav.on_sighting(world.t, z, belief(), est.sign_probabilities(z))
                _check_transitions(nav, n_before, model, world, res, belief())
                if plan is not None:
                    exe.set_plan(plan)
        if exe.status in ("done", "failed"):
            status = exe.status
            n_before = len(nav.transitions)
            plan = nav.on_done(world.t, belief()) if status == "done" else nav.on_goal_failed(world.t, belief())
            _check_transitions(nav, n_before, model, world, res, belief())
            exe.set_plan(plan or [])
            if not plan and not nav.finished:
                exe.status = "done"  # nothing to do: ask again next tick
        if world.t >= next_tick:
            next_tick = world.t + 0.5
            plan = nav.on_tick(world.t, belief())
            if plan is not None:
                exe.set_plan(plan)
            b = belief()
            if record:
                res.trajectory.append((world.t, *world.pose, *b.mean, phase))
            truth = model.state_index(*world.pose[:, None])[0]
            truth_name = model.state_name(int(truth)) if truth >= 0 else None
            tracking = truth_name is not None and (b.node, b.heading) == (truth_name[0], truth_name[1].name)
            if tracking and b.probability >= nav_cfg.confidence_threshold and phase != "lifted":
                # tracking: confident and right about (node, heading); a wrong mode counts in the wrong transitions
                tracking_err.append(math.hypot(b.mean[0] - world.pose[0], b.mean[1] - world.pose[1]))
            if phase == "after":
                ok = truth_name is not None and (b.node, b.heading) == (truth_name[0], truth_name[1].name) \
                    and b.probability >= nav_cfg.confidence_threshold
                reloc_candidate = (reloc_candidate or world.t) if ok else None
                if ok and res.relocalise_s is None and world.t - reloc_candidate >= RELOCALISED_HOLD_S:
                    res.relocalise_s = reloc_candidate - put_down_t
                    res.relocalise_m = world.distance_m - put_down_dist
                    if record:
                        res.particles_at["relocalised"] = _particles(est)
                if shadow and res.exact_relocalise_s is None:
                    sb = shadow.belief()
                    ok_x = truth_name is not None and (sb.node, sb.heading) == (truth_name[0], truth_name[1].name) \
                        and sb.probability >= nav_cfg.confidence_threshold
                    exact_candidate = (exact_candidate or world.t) if ok_x else None
                    if ok_x and world.t - exact_candidate >= RELOCALISED_HOLD_S:
                        res.exact_relocalise_s = exact_candidate - put_down_t
        if verbose:
            for t_msg, msg in nav.log[log_seen:]:
                verbose(f"[{t_msg:7.1f} s] {msg}")
            log_seen = len(nav.log)
    res.sim_time_s = round(world.t, 2)
    res.cpu_s = round(time.process_time() - cpu0, 3)
    res.collisions = world.collisions
    res.transitions = len(nav.transitions)
    res.update_ms_median = round(float(np.median(update_ms)), 4) if update_ms else 0.0
    res.update_cpu_ms_median = round(float(np.median(update_cpu_ms)), 4) if update_cpu_ms else 0.0
    res.tracking_rmse_m = round(float(np.sqrt(np.mean(np.square(tracking_err)))), 4) if tracking_err else None
    s = int(model.state_index(*world.pose[:, None])[0])
    res.end_node = model.state_name(s)[0] if s >= 0 else None
    if res.oracle_node is None:
        res.oracle_node = oracle_end(model, start_pose)
    stopped = nav.state.name == "STOPPED" and "STOP" in nav.stop_reason
    at_end = res.end_node == res.oracle_node and math.dist(world.pose[:2], model.nodes[res.oracle_node].centre) \
        <= model.node_radius_m
    res.success = bool(stopped and at_end and res.wrong_transitions == 0)
    res.outcome = ("success" if res.success else "wrong transition" if res.wrong_transitions else
                   "stopped at wrong place" if stopped else nav.stop_reason or
                   ("timeout" if world.t >= max_time_s else nav.state.name.lower()))
    return res


def _check_transitions(nav, n_before: int, model: MapModel, world: SimWorld, res: TrialResult, belief) -> None:
    """Score transitions executed since n_before against the truth: was the robot where it believed?"""
    for tr in nav.transitions[n_before:]:
        s = int(model.state_index(*world.pose[:, None])[0])
        true_node = model.state_name(s)[0] if s >= 0 else None
        if true_node != tr.node:
            res.wrong_transitions += 1


def _particles(est) -> np.ndarray | None:
    p = getattr(est, "poses", None)
    return None if p is None else p[:: max(1, len(p) // 500)].copy()
