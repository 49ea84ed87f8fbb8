"""The mission navigator: a state machine on the estimator's belief.

States: LOCALISING (gather evidence: look around, drive on), READING_SIGN (at
an intersection, waiting for its sign), DISCOVERY (the original's rotation
routine), DRIVING (a leg to the next intersection), KIDNAPPED, STOPPED,
FAILED. Events: start, tick, sighting, done (the executor finished the plan),
goal failed, kidnapped, released.

The transition tables run on the most likely (node, heading) and only when its
probability reaches ``confidence_threshold``: below it the navigator gathers
evidence and never executes a transition on a guess. A sign's command is used
only when the sign is one of the believed node's own signs: the sighting's
position under the believed pose must fall on that sign in the map. The
command then applies with the heading of the side that sign faces (road-sign
semantics), and the output is a goal pose in the map frame.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from ..config import require
from ..estimation.records import Belief, Sighting
from ..headings import Command, Heading
from ..mapmodel import MapModel, Sign
from ..perception.payload import parse_payload
from .actions import Action, DriveForward, DriveTo, Wait
from .discovery import discovery_sequence


class NavState(enum.Enum):
    LOCALISING = "LOCALISING"
    READING_SIGN = "READING_SIGN"
    DISCOVERY = "DISCOVERY"
    DRIVING = "DRIVING"
    KIDNAPPED = "KIDNAPPED"
    STOPPED = "STOPPED"
    FAILED = "FAILED"


@dataclass(frozen=True)
class NavigatorConfig:
    confidence_threshold: float = 0.97  # act on the belief only at or above this probability
    sign_wait_s: float = 1.5  # at an intersection, wait this long for its sign before discovery
    max_discoveries: int = 2  # discovery routines at one intersection before moving on
    explore_distance_m: float = 10.0  # drive this far ahead (or to a wall) when the belief is not sure enough
    lead_probability: float = 0.5  # unsure but above this: drive on to the node ahead (never a transition)
    max_explorations: int = 15  # evidence-gathering rounds before the mission fails
    sign_match_radius_m: float = 1.0  # a sighting must land this close to the sign it is taken for
    command_memory_s: float = 8.0  # a sign read on the way in is used on arrival if this recent

    def __post_init__(self):
        require("navigator", "confidence_threshold", self.confidence_threshold,
                0.5 < self.confidence_threshold <= 1.0, "must be in (0.5, 1]")
        require("navigator", "sign_wait_s", self.sign_wait_s, self.sign_wait_s >= 0, "must be >= 0")
        require("navigator", "max_discoveries", self.max_discoveries, self.max_discoveries >= 1, "must be >= 1")
        require("navigator", "explore_distance_m", self.explore_distance_m, self.explore_distance_m > 0, "must be > 0")
        require("navigator", "sign_match_radius_m", self.sign_match_radius_m, self.sign_match_radius_m > 0,
                "must be > 0")


@dataclass
class Transition:
    t: float
    node: str
    heading: str
    command: str
    next_node: str | None
    next_heading: str | None
    probability: float


@dataclass
class Navigator:
    map: MapModel
    config: NavigatorConfig = field(default_factory=NavigatorConfig)
    state: NavState = NavState.LOCALISING
    log: list[tuple[float, str]] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)

    def __post_init__(self):
        self._discoveries = 0
        self._explorations = 0
        self._pending: tuple[float, Sign, Command] | None = None
        self._leg: DriveTo | None = None
        self._reapproached: str | None = None  # the node last re-approached after a failed discovery
        self.stop_reason = ""

    # -- events -------------------------------------------------------------------------------
    def start(self, t: float, belief: Belief) -> list[Action]:
        self._say(t, "mission start: looking around")
        return self._localise(t, belief, look=True)

    def on_tick(self, t: float, belief: Belief) -> list[Action] | None:
        """Periodic check; returns a new plan only when the state changes."""
        if self.state == NavState.LOCALISING and self._confident(belief):
            return self._act_on_belief(t, belief)
        return None

    def on_sighting(self, t: float, z: Sighting, belief: Belief) -> list[Action] | None:
        parsed = parse_payload(z.payload)
        if parsed is None or self.state in (NavState.KIDNAPPED, NavState.STOPPED, NavState.FAILED):
            return None
        sign = self._own_sign(z, parsed, belief)
        if sign is None:
            return None
        if self.state == NavState.DRIVING:
            if self._leg is not None and sign.node == self._leg.node:
                self._pending = (t, sign, parsed.command)  # read on the way in: used on arrival
            return None
        if self.state in (NavState.READING_SIGN, NavState.DISCOVERY, NavState.LOCALISING):
            if self._confident(belief) and sign.node == belief.node and self._at_node(belief):
                return self._execute(t, belief, sign, parsed.command)
        return None

    def on_done(self, t: float, belief: Belief) -> list[Action] | None:
        """The executor finished the current plan."""
        if self.state == NavState.DRIVING:
            return self._arrived(t, belief)
        if self.state == NavState.READING_SIGN:
            self.state = NavState.DISCOVERY
            self._say(t, f"no sign read at {belief.node}: discovery")
            return discovery_sequence()
        if self.state == NavState.DISCOVERY:
            self._discoveries += 1
            if self._discoveries < self.config.max_discoveries:
                return discovery_sequence()
            if self._confident(belief) and self._at_node(belief) and self._reapproached != belief.node:
                # sure of the node but no sign in view: it may be behind the robot (localised past it);
                # its nearest approach point, facing in, is where a sign of this node can be read
                return self._reapproach(t, belief)
            self._say(t, "discovery found no sign here: gathering evidence elsewhere")
            return self._localise(t, belief, look=False)
        if self.state == NavState.LOCALISING:
            if self._confident(belief):
                return self._act_on_belief(t, belief)
            return self._localise(t, belief, look=self._explorations % 2 == 1)
        return None

    def on_goal_failed(self, t: float, belief: Belief) -> list[Action]:
        self._say(t, "goal failed: relocalising")
        return self._localise(t, belief, look=True)

    def on_kidnapped(self, t: float) -> list[Action]:
        if self.state not in (NavState.STOPPED, NavState.FAILED):
            self._say(t, "kidnapped: goal cancelled, waiting to be put down")
            self.state = NavState.KIDNAPPED
        self._pending = None
        return []

    def on_released(self, t: float, belief: Belief) -> list[Action]:
        if self.state != NavState.KIDNAPPED:
            return []
        self._say(t, "put down: relocalising from scratch")
        self._explorations = 0
        self._reapproached = None
        return self._localise(t, belief, look=True)

    @property
    def finished(self) -> bool:
        return self.state in (NavState.STOPPED, NavState.FAILED)

    # -- decisions ----------------------------------------------------------------------------
    def _confident(self, belief: Belief) -> bool:
        return belief.probability >= self.config.confidence_threshold and not belief.global_uncertainty

    def _at_node(self, belief: Belief) -> bool:
        cx, cy = self.map.nodes[belief.node].centre
        return math.hypot(belief.mean[0] - cx, belief.mean[1] - cy) <= self.map.node_radius_m

    def _localise(self, t: float, belief: Belief, look: bool) -> list[Action]:
        self.state = NavState.LOCALISING
        self._explorations += 1
        if self._explorations > self.config.max_explorations:
            self.state = NavState.FAILED
            self.stop_reason = "could not localise"
            self._say(t, "giving up: the belief never became sure enough")
            return []
        if look:
            return discovery_sequence()
        if belief.probability >= self.config.lead_probability and not belief.global_uncertainty \
                and not self._at_node(belief):
            # unsure, but with a lead: the corridor it is most likely in goes on to that node; driving
            # there is no transition, and the signs on the way separate the hypotheses
            plan = self._drive(t, belief.node, Heading[belief.heading], via=None)
            self.state = NavState.LOCALISING
            self._leg = None
            return plan
        return [DriveForward(self.config.explore_distance_m)]

    def _act_on_belief(self, t: float, belief: Belief) -> list[Action]:
        self._say(t, f"localised: {belief.node}/{belief.heading} p={belief.probability:.2f}")
        self._explorations = 0
        if self._at_node(belief):
            self.state = NavState.READING_SIGN
            self._discoveries = 0
            return [Wait(self.config.sign_wait_s)]
        # between intersections: continue to the one ahead (no sign, no transition)
        return self._drive(t, belief.node, Heading[belief.heading], via=None)

    def _arrived(self, t: float, belief: Belief) -> list[Action]:
        leg = self._leg
        self._leg = None
        if not self._confident(belief) or leg is None or belief.node != leg.node:
            self._say(t, f"arrived but unsure ({belief.node}/{belief.heading} p={belief.probability:.2f})")
            return self._localise(t, belief, look=True)
        self._discoveries = 0
        pending, self._pending = self._pending, None
        if pending and t - pending[0] <= self.config.command_memory_s and pending[1].node == belief.node:
            return self._execute(t, belief, pending[1], pending[2])
        self.state = NavState.READING_SIGN
        return [Wait(self.config.sign_wait_s)]

    def _reapproach(self, t: float, belief: Belief) -> list[Action]:
        node = belief.node
        x, y = belief.mean[:2]
        arrivals = [h for h in Heading if self.map.has_approach(node, h)]
        if not arrivals:
            return self._localise(t, belief, look=False)
        heading = min(arrivals, key=lambda h: math.dist((x, y), self.map.approach_point(node, h)))
        self._reapproached = node
        self._say(t, f"no sign in view at {node}: back to its {heading.name} approach to read it")
        return self._drive(t, node, heading, via=None)

    def _execute(self, t: float, belief: Belief, sign: Sign, command: Command) -> list[Action]:
        self._reapproached = None
        heading = next(h for h, side in self.map.arrival_sides.items() if side == sign.side)
        nxt = self.map.next_state(sign.node, heading, command)
        self.transitions.append(Transition(t, sign.node, heading.name, command.value,
                                           nxt[0] if nxt else None, nxt[1].name if nxt else None,
                                           belief.probability))
        if command == Command.STOP:
            self.state = NavState.STOPPED
            self.stop_reason = f"STOP at {sign.node}"
            self._say(t, f"STOP read at {sign.node}: mission complete")
            return []
        if nxt is None:
            self._say(t, f"dead end: {command.value} at {sign.node} heading {heading.name} leads nowhere")
            self.state = NavState.DISCOVERY
            self._discoveries += 1
            if self._discoveries >= self.config.max_discoveries:
                self.state = NavState.STOPPED
                self.stop_reason = f"dead end at {sign.node}"
                return []
            return discovery_sequence()
        self._say(t, f"{sign.node}/{heading.name} {command.value} -> {nxt[0]}/{nxt[1].name} "
                     f"(p={belief.probability:.2f})")
        return self._drive(t, nxt[0], nxt[1], via=sign.node)

    def _drive(self, t: float, node: str, heading: Heading, via: str | None) -> list[Action]:
        # a robot facing across a corridor believes itself bound for a node it cannot arrive at with that
        # heading: then the node's centre is the goal
        goal = self.map.approach_point(node, heading) if self.map.has_approach(node, heading) else \
            self.map.nodes[node].centre
        waypoints = ((self.map.nodes[via].centre,) if via else ()) + (goal,)
        self._leg = DriveTo(tuple(waypoints), self.map.heading_yaw(heading), node, heading.name)
        self._pending = None
        self.state = NavState.DRIVING
        return [self._leg]

    def _own_sign(self, z: Sighting, parsed, belief: Belief) -> Sign | None:
        """The believed node's sign this sighting lands on, if any."""
        x, y, yaw = belief.mean
        sx = x + z.range_m * math.cos(yaw + z.bearing_rad)
        sy = y + z.range_m * math.sin(yaw + z.bearing_rad)
        best, best_d = None, self.config.sign_match_radius_m
        for s in self.map.signs:
            if s.command != parsed.command or (parsed.sign_id is not None and s.sign_id != parsed.sign_id):
                continue
            d = math.hypot(s.x - sx, s.y - sy)
            if d <= best_d:
                best, best_d = s, d
        return best

    def _say(self, t: float, text: str) -> None:
        self.log.append((t, text))

