"""The original system's navigator, as a baseline in the same simulator.

Faithful to the seed: the start node is the one whose approach point is
nearest to the typed start pose; it trusts that every leg ends where it was
sent (current node := next node when the leg is dispatched); any sign read on
arrival is obeyed; NOSIGNAL starts discovery; after a put-down it assumes the
robot is back where its last leg started and repeats that leg. Deviation, in
its favour: it reads the sign at the start node instead of first driving
STRAIGHTON blindly.
"""

from __future__ import annotations

import math

from ..headings import Command, Heading
from ..mapmodel import MapModel
from ..payload import parse_payload
from ..records import Belief, Sighting
from .actions import Action, DriveTo, Wait
from .decisions import NavState, Transition
from .discovery import discovery_sequence


def find_nearest_point(model: MapModel, x: float, y: float) -> str:
    """The seed's localisation: the node owning the approach point nearest to (x, y)."""
    best, best_d = None, math.inf
    for n in model.nodes.values():
        for px, py in n.approach.values():
            d = math.hypot(px - x, py - y)
            if d < best_d:
                best, best_d = n.name, d
    return best


class BaselineNavigator:
    def __init__(self, model: MapModel, start_pose: tuple[float, float, float], start_heading: Heading,
                 estimator=None, sign_wait_s: float = 1.5):
        self.map = model
        self.estimator = estimator  # a DeadReckoning, told where the robot was 'put back'
        self.current = (find_nearest_point(model, start_pose[0], start_pose[1]), start_heading)
        self.previous: tuple[str, Heading] | None = None
        self.leg: DriveTo | None = None
        self.state = NavState.READING_SIGN
        self.sign_wait_s = sign_wait_s
        self.discoveries = 0
        self.log: list[tuple[float, str]] = []
        self.transitions: list[Transition] = []
        self.stop_reason = ""

    @property
    def finished(self) -> bool:
        return self.state in (NavState.STOPPED, NavState.FAILED)

    def start(self, t: float, belief: Belief) -> list[Action]:
        self.log.append((t, f"baseline start at {self.current[0]}/{self.current[1].name} (nearest point)"))
        return [Wait(self.sign_wait_s)]

    def on_tick(self, t, belief):
        return None

    def on_sighting(self, t: float, z: Sighting, belief: Belief, signs=None) -> list[Action] | None:
        """The original obeyed any sign it read (``signs``, the association, is ignored)."""
        parsed = parse_payload(z.payload)
        if parsed is None or self.state not in (NavState.READING_SIGN, NavState.DISCOVERY):
            return None
        return self._perform(t, parsed.command)

    def on_done(self, t: float, belief: Belief) -> list[Action] | None:
        if self.state == NavState.DRIVING:
            self.state = NavState.READING_SIGN
            return [Wait(self.sign_wait_s)]
        if self.state == NavState.READING_SIGN or (self.state == NavState.DISCOVERY and self.discoveries < 3):
            self.state = NavState.DISCOVERY
            self.discoveries += 1
            return discovery_sequence()
        if self.state == NavState.DISCOVERY:
            self.state = NavState.FAILED
            self.stop_reason = "no sign found"
        return None

    def on_goal_failed(self, t, belief):
        self.state = NavState.FAILED
        self.stop_reason = "goal failed"
        return []

    def on_kidnapped(self, t: float) -> list[Action]:
        self.state = NavState.KIDNAPPED
        return []

    def on_released(self, t: float, belief: Belief) -> list[Action]:
        if self.previous is None or self.leg is None:
            self.state = NavState.READING_SIGN
            return [Wait(self.sign_wait_s)]
        # "reset the current position to the previous one" and repeat the leg
        node, heading = self.previous
        if self.estimator is not None:
            x, y = self.map.approach_point(node, heading) if self._arrivable(node, heading) else \
                self.map.nodes[node].centre
            self.estimator.put_back((x, y, self.map.heading_yaw(heading)))
        self.log.append((t, f"baseline: assumes it is back at {node}, repeats the leg to {self.leg.node}"))
        self.state = NavState.DRIVING
        return [self.leg]

    def _arrivable(self, node, heading) -> bool:
        return self.map.arrival_sides[heading] in self.map.nodes[node].approach

    def _perform(self, t: float, command: Command) -> list[Action] | None:
        node, heading = self.current
        if command == Command.STOP:
            self.transitions.append(Transition(t, node, heading.name, "STOP", None, None, 1.0))
            self.state = NavState.STOPPED
            self.stop_reason = f"STOP (believed at {node})"
            return []
        nxt = self.map.next_state(node, heading, command)
        self.transitions.append(Transition(t, node, heading.name, command.value, nxt[0] if nxt else None,
                                           nxt[1].name if nxt else None, 1.0))
        if nxt is None:
            self.state = NavState.FAILED
            self.stop_reason = f"no transition for {command.value} at {node}/{heading.name}"
            return []
        goal = self.map.approach_point(*nxt)
        self.leg = DriveTo((self.map.nodes[node].centre, goal), self.map.heading_yaw(nxt[1]), nxt[0], nxt[1].name)
        self.previous, self.current = self.current, nxt
        self.discoveries = 0
        self.state = NavState.DRIVING
        return [self.leg]
