"""Scenarios: one YAML file describes a run of the simulator (map, start, kidnaps, world, robot).

``qrnav demo --scenario FILE`` and ``qrnav experiment kidnap --scenario FILE``
read them (shipped ones by name: ``kidnap``, ``demo-diem``, ``demo-grid3``);
command-line flags override their leaves. Read by the project's strict
reader: an unknown key is refused with a suggestion, a bad value names the
file and its key path.

A trial's plan (``plan_trial``) depends only on (seed, trial index): the
start arrival, and for each kidnap the share of the route still to drive at
which the robot is lifted, how long it is held and where it is put down.
Every navigator runs the same plans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from qrnav_prob.config import Node, parse_yaml, read_text_file, require, suggest
from qrnav_prob.errors import ConfigError
from qrnav_prob.headings import Heading
from qrnav_prob.mapmodel import MapModel
from qrnav_prob.robot.config import RobotConfig
from qrnav_prob.settings import Settings, param, read_settings, section

from .world import PUT_DOWN_CLEARANCE_M, ROBOT_RADIUS_M, WorldConfig

PUT_DOWN_KINDS = ("free", "approach")


@dataclass(frozen=True)
class KidnapConfig(Settings):
    kidnaps: int = param(1, "lifts per trial", lo=0, hi=20)
    lift_share_min: float = param(0.15, "a lift comes after this share of the route still to drive, at least", lo=0.0,
                                  hi=1.0)
    lift_share_max: float = param(0.85, "... and at most", lo=0.0, hi=1.0)
    lift_min_s: float = param(3.0, "the robot is held up this long, at least", unit="s", lo=0.0, hi=600.0)
    lift_max_s: float = param(8.0, "... and at most", unit="s", lo=0.0, hi=600.0)
    put_down: str = param("free", "free: a random free pose; approach: a random approach point (random heading "
                                  "either way)", choices=PUT_DOWN_KINDS)
    announced: bool = param(True, "the base reports the lift (kidnap_status); false: a silent kidnap")
    at_s: float = param(-1.0, "lift at this simulated time instead of by route share (-1: by route share)",
                        unit="s", lo=-1.0)
    put_down_pose: tuple[float, ...] = param((), "put down here, [x, y, yaw in degrees], instead of at random")

    def check(self):
        require("kidnap", "lift_share_max", self.lift_share_max, self.lift_share_max >= self.lift_share_min,
                "must be >= lift_share_min")
        require("kidnap", "lift_max_s", self.lift_max_s, self.lift_max_s >= self.lift_min_s, "must be >= lift_min_s")
        require("kidnap", "put_down_pose", self.put_down_pose, len(self.put_down_pose) in (0, 3)
                and all(math.isfinite(float(v)) for v in self.put_down_pose), "[x, y, yaw_deg] or empty")


@dataclass(frozen=True)
class Scenario(Settings):
    name: str = param("kidnap", "scenario name")
    map: str = param("diem", "a built-in map (diem, grid3, tee) or a map file")
    start: str = param("random", "the start arrival NODE/HEADING (e.g. A/WEST), or random")
    max_time_s: float = param(900.0, "simulated seconds before a trial is a timeout", unit="s", lo=0.0, lo_open=True,
                              hi=86400.0)
    kidnap: KidnapConfig = section(KidnapConfig, "when and where the robot is lifted and put down")
    world: WorldConfig = section(WorldConfig, "the simulated world")
    robot: RobotConfig = section(RobotConfig, "the robot's configuration (as on the robot)")


@dataclass
class KidnapEvent:
    share: float  # of the route still to drive at which the lift comes
    duration_s: float
    pose: tuple[float, float, float]  # where the robot is put down (the world keeps it clear of obstacles)


@dataclass
class TrialPlan:
    index: int
    seed: int  # the world's and the robot's seeds derive from it
    start: tuple[str, Heading]
    kidnaps: list[KidnapEvent] = field(default_factory=list)
    announced: bool = True
    at_s: float = -1.0


def scenario_names() -> list[str]:
    folder = resources.files("sim").joinpath("scenarios")
    return sorted(p.name.removesuffix(".yaml") for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_scenario(name_or_path: str) -> Scenario:
    names = scenario_names()
    if name_or_path in names:
        path = str(resources.files("sim").joinpath("scenarios", f"{name_or_path}.yaml"))
    elif name_or_path.endswith((".yaml", ".yml")):
        path = name_or_path
    else:
        raise ConfigError("--scenario", f"unknown scenario '{name_or_path}'{suggest(name_or_path, names)}; one of "
                                        f"{', '.join(names)} or a YAML file")
    return read_settings(Scenario, Node(parse_yaml(read_text_file(path), path), path, ""))


def parse_start(model: MapModel, text: str) -> tuple[str, Heading] | None:
    """NODE/HEADING as an arrival state of the map, or None for 'random'."""
    if text == "random":
        return None
    node, _, heading = text.partition("/")
    try:
        state = (node, Heading[heading.upper()])
    except KeyError:
        raise ConfigError("start", f"'{text}': expected NODE/HEADING (e.g. A/WEST) or random") from None
    if state not in model.arrival_states():
        raise ConfigError("start", f"'{text}' is not an arrival state of {model.name}")
    return state


def plan_trial(model: MapModel, scenario: Scenario, seed: int, index: int) -> TrialPlan:
    """The plan of trial ``index``: a function of (seed, index) and the scenario only."""
    rng = np.random.default_rng([seed, index])
    states = [s for s in model.arrival_states() if s[0] != model.stop_node] or model.arrival_states()
    start = parse_start(model, scenario.start) or states[int(rng.integers(len(states)))]
    k = scenario.kidnap
    events = []
    for _ in range(k.kidnaps):
        share = float(rng.uniform(k.lift_share_min, k.lift_share_max))
        duration = float(rng.uniform(k.lift_min_s, k.lift_max_s))
        if k.put_down_pose:
            x, y, yaw_deg = (float(v) for v in k.put_down_pose)
            pose = (x, y, math.radians(yaw_deg))
        elif k.put_down == "approach":
            node, heading = model.arrival_states()[int(rng.integers(len(model.arrival_states())))]
            pose = (*model.approach_point(node, heading), float(rng.uniform(-math.pi, math.pi)))
        else:
            pose = _random_free_pose(model, rng)
        events.append(KidnapEvent(share, duration, pose))
    world_seed = int(np.random.default_rng([seed, index, 7]).integers(2**31))
    return TrialPlan(index, world_seed, start, events, k.announced, k.at_s)


def _random_free_pose(model: MapModel, rng: np.random.Generator) -> tuple[float, float, float]:
    """A pose clear of the walls (obstacles are the world's business at put-down time)."""
    ring = np.linspace(0, 2 * math.pi, 12, endpoint=False)
    while True:
        x, y = model.free.sample(1, rng)[0]
        if model.free.clearances(x, y, ring, 1.0).min() >= ROBOT_RADIUS_M + PUT_DOWN_CLEARANCE_M:
            return float(x), float(y), float(rng.uniform(-math.pi, math.pi))
