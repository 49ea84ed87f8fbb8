# size: one state machine (the class's reason below); its pure parts live in decisions.py, goals.py, evidence.py
"""The mission navigator: a state machine on the estimator's belief.

States: LOCALISING (gather evidence), READING_SIGN (at an intersection, waiting for its sign), DISCOVERY
(the original's rotation routine), APPROACHING (a sign read from afar: turn to it and drive up to it, a
relative move that is right whichever of its hypotheses is true), DRIVING (a leg to the next intersection),
KIDNAPPED, STOPPED, FAILED. Events: start, tick, sighting, done (the executor finished the plan), goal
failed, kidnapped, released.

What decides a transition is which sign the robot reads (``Estimator.sign_probabilities``), summed over the
signs that lead to the same outcome, read from within the node's radius, at ``transition_threshold``: below
it, the navigator gathers evidence and never executes a transition on a guess. The tables take the heading
the robot arrived with: after a leg only the sign facing that arrival counts; after a discovery rotation the
side of the sign read gives it. Decisions at a node need the node to be sure at ``confidence_threshold``,
the lower (a wrong one costs a leg, not the mission); driving on to the node ahead needs the (node, heading)
to be. The output is a goal pose in the map frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..headings import Command, Heading
from ..mapmodel import MapModel, Sign
from ..payload import parse_payload
from ..records import Belief, Sighting, SignAssociation
from .actions import Action, DriveForward, DriveTo, Rotate, Wait
from .decisions import Decision, NavigatorConfig, NavState, Reading, Transition, sure_reading
from .discovery import discovery_sequence
from .evidence import EvidencePolicy, PolicyChoice, entropy_bits
from .goals import drive_in, meant_for, reading_point

POLICY_SEED = 6781  # the policy's draws of hypotheses: seeded by the decision's time


# size: the mission state machine: every handler reads and sets the same state, and splitting it would pass it around
@dataclass
class Navigator:
    map: MapModel
    config: NavigatorConfig = field(default_factory=NavigatorConfig)
    state: NavState = NavState.LOCALISING
    log: list[tuple[float, str]] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    decisions: list[Decision] = field(default_factory=list)

    def __post_init__(self):
        self._discoveries = 0
        self._explorations = 0
        self._pending: tuple[Reading, Sign, Command, float] | None = None  # (reading, sign, command, probability)
        self._approached: tuple[Sign, Command, float, Reading] | None = None  # the sure sign an approach drives to
        self._arrived_heading: str | None = None  # after a leg: the heading whose sign the tables apply to
        self._leg: DriveTo | None = None
        self._closing: DriveTo | None = None  # after a STOP read at the node's edge: the drive in to its centre
        self._reapproached: str | None = None  # the node last re-approached after a failed discovery
        self._gave_up_at: str | None = None  # a node where no sign could be read: leaving it, not waiting there
        self._approaches = 0  # signs driven up to since the last transition or put-down
        self._failed_legs: dict[tuple, list[float]] = {}  # (node, heading, goal) -> when its goal failed
        self._unsure_since: float | None = None  # when the current evidence gathering began
        self._policy: EvidencePolicy | None = None
        self._look_first = True  # at the start and after a put-down: read the view here before turning away
        self._hypotheses = None  # () -> (poses, weights, scan): what the active policy decides on
        self._evidence_blocked = False  # the last policy drive failed (blocked): no drive around a block next
        self.policy_choices: list[tuple[float, PolicyChoice]] = []
        self._chosen_at_bits: float | None = None  # the belief's entropy when the evidence action was chosen
        self.stop_reason = ""

    def use_evidence(self, policy: EvidencePolicy, hypotheses) -> None:
        """Give the active policy its model and the belief's hypotheses: ``hypotheses()`` -> (poses, weights,
        scan, whether the camera has looked at the current view already, the views already seen relative to the
        robot now)."""
        self._policy, self._hypotheses = policy, hypotheses

    # -- events -------------------------------------------------------------------------------
    def start(self, t: float, belief: Belief) -> list[Action]:
        self._say(t, "mission start: looking around")
        self._look_first = True
        return self._localise(t, belief, look=True)

    def on_tick(self, t: float, belief: Belief) -> list[Action] | None:
        """Periodic check; returns a new plan only when the state changes."""
        if self.state == NavState.LOCALISING and belief.node != self._gave_up_at and \
                (self._sure_at_node(belief) or self._confident(belief)):
            return self._act_on_belief(t, belief)
        return None

    def on_sighting(self, t: float, z: Sighting, belief: Belief, signs: SignAssociation) -> list[Action] | None:
        """A sighting, with ``signs`` (which map sign it is) from the estimator that fused it."""
        parsed = parse_payload(z.payload)
        if parsed is None or self.state in (NavState.KIDNAPPED, NavState.STOPPED, NavState.FAILED):
            return None
        read = self._sure_reading(signs, parsed.command)
        if read is None:
            return self._replan(t, belief)
        sign, p, p_near = read
        reading = Reading(t, z.bearing_rad)
        if self.state == NavState.DRIVING:
            if self._leg is not None and sign.node == self._leg.node and meant_for(self.map, sign, self._leg.heading):
                self._pending = (reading, sign, parsed.command, p)  # read on the way in: used on arrival
            return None
        if self.state not in (NavState.READING_SIGN, NavState.DISCOVERY, NavState.LOCALISING,
                              NavState.APPROACHING):
            return None
        if self.state == NavState.READING_SIGN and not meant_for(self.map, sign, self._arrived_heading):
            return None  # another side's sign, read askew: the tables apply to the heading the leg arrived with
        if p_near >= self._transition_threshold():
            return self._execute(t, sign, parsed.command, p_near, reading, belief)
        if self.state == NavState.APPROACHING:  # on its way to the sign: what decides is read on arrival
            return None
        if self._approaches >= self.config.max_approaches:  # as near as it gets: the sign is sure
            if parsed.command == Command.STOP:  # ... but a mission ends at its node: go there on the map
                self._say(t, f"STOP of {sign.node} read from {z.range_m:.1f} m after {self._approaches} approaches: "
                             f"driving to its approach")
                return self._drive(t, sign.node, self.map.heading_of_side(sign.side), via=None)
            return self._execute(t, sign, parsed.command, p, reading, belief)
        # sure which sign, not that it is read from its node: turn to it and drive up to it
        self._approaches += 1
        self._approached = (sign, parsed.command, p, reading)
        self.state = NavState.APPROACHING
        self._decide(t, "approach", sign.node, self.map.heading_of_side(sign.side).name, sign.key, p, reading)
        self._say(t, f"{sign.command.value} of {sign.node} read from {z.range_m:.1f} m (p={p:.2f}, from within "
                     f"its radius {p_near:.2f}): approaching it")
        return [Rotate(z.bearing_rad, 0.0),
                DriveForward(max(z.range_m - self.config.approach_standoff_m, 0.05), explore=False)]

    def on_done(self, t: float, belief: Belief) -> list[Action] | None:
        """The executor finished the current plan."""
        if self._closing is not None:
            return self._stopped(t, self._closing.node)
        if self.state == NavState.DRIVING:
            return self._arrived(t, belief)
        if self.state == NavState.APPROACHING:
            approached, self._approached = self._approached, None
            if (approached is not None and approached[0].node == belief.node
                    and self._sure_at_node(belief, self._transition_threshold())):
                # in front of the sign it was sure of, and now sure of being at its node: that is the
                # reading from within the node (the camera does not repeat a payload it has just sent)
                sign, command, p, reading = approached
                self._say(t, f"in front of {sign.command.value} of {sign.node}, now sure of the node "
                             f"(p={belief.node_probability():.2f})")
                return self._execute(t, sign, command, min(p, belief.node_probability()), reading, belief)
            self.state = NavState.READING_SIGN  # in front of the sign: read it again from here
            return [Wait(self.config.sign_wait_s)]
        if self.state == NavState.READING_SIGN:
            self._arrived_heading = None  # discovery turns the robot: then the sign read decides the heading
            self.state = NavState.DISCOVERY
            self._say(t, f"no sign read at {belief.node}: discovery")
            return discovery_sequence()
        if self.state == NavState.DISCOVERY:
            self._discoveries += 1
            if self._discoveries < self.config.max_discoveries:
                return discovery_sequence()
            if self._sure_at_node(belief) and self._reapproached != belief.node:
                # sure of the node but no sign in view: it may be behind the robot (localised past it);
                # its nearest approach point, facing in, is where a sign of this node can be read
                return self._reapproach(t, belief)
            if self._sure_at_node(belief):
                return self._leave_node(t, belief)
            self._say(t, "discovery found no sign here: gathering evidence elsewhere")
            return self._localise(t, belief, look=False)
        if self.state == NavState.LOCALISING:
            self._gave_up_at = None  # the exploration is over: wherever it ended, the belief decides
            if self._sure_at_node(belief) or self._confident(belief):
                return self._act_on_belief(t, belief)
            return self._localise(t, belief, look=self._explorations % 2 == 1)
        return None

    def on_goal_failed(self, t: float, belief: Belief) -> list[Action]:
        """The executor gave up on a goal (blocked, or no arrival in time): look around, and do not insist.

        The same leg (node, heading, goal) is issued again at most max_leg_failures times; after that the
        navigator gathers evidence elsewhere instead of driving into the same obstacle. A drive in after a STOP
        that fails ends the mission where the robot is.
        """
        if self._closing is not None:
            return self._stopped(t, self._closing.node)
        if self._leg is not None:
            key = (self._leg.node, self._leg.heading, self._leg.waypoints[-1])
            self._failed_legs.setdefault(key, []).append(t)
            self._leg = None
        elif self.state == NavState.LOCALISING:
            self._evidence_blocked = True  # a policy drive around a block failed: the next choice keeps clear
        self._say(t, "goal failed: relocalising")
        return self._localise(t, belief, look=True)

    def on_kidnapped(self, t: float) -> list[Action]:
        if self.state not in (NavState.STOPPED, NavState.FAILED):
            self._say(t, "kidnapped: goal cancelled, waiting to be put down")
            self.state = NavState.KIDNAPPED
        self._pending = self._approached = self._arrived_heading = self._closing = None
        return []

    def on_released(self, t: float, belief: Belief) -> list[Action]:
        if self.state != NavState.KIDNAPPED:
            return []
        self._say(t, "put down: relocalising from scratch")
        self._explorations = 0
        self._look_first = True
        self._unsure_since = None
        self._approaches = 0
        self._reapproached = None
        self._gave_up_at = None
        return self._localise(t, belief, look=True)

    def resume(self, t: float, belief: Belief) -> list[Action]:
        """After a pause: go on with what was under way (the leg again, the wait for a sign), else look around."""
        if self.state == NavState.DRIVING and self._closing is not None:
            return [self._closing]
        if self.state == NavState.DRIVING and self._leg is not None:
            self._say(t, "resumed: the leg again")
            return [self._leg]
        if self.state == NavState.READING_SIGN:
            return [Wait(self.config.sign_wait_s)]
        if self.finished or self.state == NavState.KIDNAPPED:
            return []
        self._say(t, "resumed: looking around")
        return self._localise(t, belief, look=True)

    @property
    def finished(self) -> bool:
        return self.state in (NavState.STOPPED, NavState.FAILED)

    # -- decisions ----------------------------------------------------------------------------
    def _confident(self, belief: Belief) -> bool:
        """Sure of the (node, heading): enough to drive on to the node ahead."""
        return belief.probability >= self.config.confidence_threshold and not belief.global_uncertainty

    def _sure_at_node(self, belief: Belief, threshold: float | None = None) -> bool:
        """Sure of the node (any heading; at ``threshold``, by default confidence_threshold) and within its
        radius: enough to wait for or look for its sign."""
        threshold = self.config.confidence_threshold if threshold is None else threshold
        return belief.node_probability() >= threshold and not belief.global_uncertainty and self._at_node(belief)

    def _sure_reading(self, signs: SignAssociation, command: Command) -> tuple[Sign, float, float] | None:
        return sure_reading(self.map, signs, command, self._transition_threshold())

    def _transition_threshold(self) -> float:
        """A wrong transition loses the mission; a wrong drive on costs a leg that the next sign corrects. So a
        reading is acted on at the stricter threshold, never below the one for the rest."""
        return max(self.config.transition_threshold, self.config.confidence_threshold)

    def _at_node(self, belief: Belief) -> bool:
        cx, cy = self.map.nodes[belief.node].centre
        return math.hypot(belief.mean[0] - cx, belief.mean[1] - cy) <= self.map.node_radius_m

    def _explore_more(self, t: float) -> bool:
        """Count an evidence-gathering round; False (and FAILED) once the budget is spent since a transition:
        max_explorations rounds for the passive policy, localise_budget_s seconds for the active one."""
        self.state = NavState.LOCALISING
        self._arrived_heading = None
        self._explorations += 1
        if self._unsure_since is None:
            self._unsure_since = t
        if self._active:
            spent = t - self._unsure_since > self.config.localise_budget_s
        else:
            spent = self._explorations > self.config.max_explorations
        if spent:
            self.state = NavState.FAILED
            self.stop_reason = "could not localise"
            self._say(t, "giving up: the belief never became sure enough")
            return False
        return True

    @property
    def _active(self) -> bool:
        return self.config.policy == "active" and self._policy is not None

    def _localise(self, t: float, belief: Belief, look: bool) -> list[Action]:
        if not self._explore_more(t):
            return []
        if self._active:
            return self._choose_evidence(t, belief)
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

    def _replan(self, t: float, belief: Belief) -> list[Action] | None:
        """Mid-action, the active policy chooses again once a sighting has settled replan_bits of the belief:
        the action was chosen for hypotheses that are gone (``EvidencePolicyConfig.replan_bits``)."""
        drop = self.config.evidence.replan_bits
        if not drop or not self._active or self.state != NavState.LOCALISING or self._chosen_at_bits is None:
            return None
        settled = self._chosen_at_bits - entropy_bits(belief.distribution)
        if settled < drop:
            return None
        self._say(t, f"evidence: {settled:.2f} bits settled on the way: choosing again")
        return self._choose_evidence(t, belief)

    def _choose_evidence(self, t: float, belief: Belief) -> list[Action]:
        """The active policy's next look or drive (the passive exploration when nothing is worth it)."""
        self._chosen_at_bits = entropy_bits(belief.distribution)
        poses, weights, scan, looked_here, seen = self._hypotheses()
        look_first, self._look_first = self._look_first, False
        if look_first and not looked_here:
            # the decision is made before the camera has read this view (a put-down is reported at once, frames
            # come later): what is in front of the robot costs only this wait, and a turn would lose it
            self._say(t, "evidence: reading the view here first")
            return [Wait(self.config.sign_wait_s)]
        rng = np.random.default_rng([POLICY_SEED, int(round(t * 1e3))])  # the same inputs, the same choice
        around, self._evidence_blocked = not self._evidence_blocked, False
        choice = self._policy.choose(poses, weights, scan, rng,
                                     [DriveForward(self.config.explore_distance_m)], looked_here, seen, around)
        self.policy_choices.append((t, choice))
        what = choice.candidate.label if choice.candidate else "explore ahead"
        self._say(t, f"evidence: {what} (expected {choice.gain_bits:.2f} of {choice.entropy_bits:.2f} bits in "
                     f"{choice.seconds:.0f} s)")
        return choice.plan

    def _act_on_belief(self, t: float, belief: Belief) -> list[Action]:
        self._unsure_since = None  # sure now: a later doubt starts a new budget
        if self._sure_at_node(belief):
            self._say(t, f"localised at {belief.node} p={belief.node_probability():.2f}")
            self._decide(t, "at_node", belief.node, None, None, belief.node_probability())
            self.state = NavState.READING_SIGN
            self._arrived_heading = None  # localised, not arrived by a leg: any of the node's signs decides
            self._discoveries = 0
            return [Wait(self.config.sign_wait_s)]
        # between intersections: continue to the one ahead (no sign, no transition)
        self._say(t, f"localised: {belief.node}/{belief.heading} p={belief.probability:.2f}")
        self._decide(t, "drive_on", belief.node, belief.heading, None, belief.probability)
        return self._drive(t, belief.node, Heading[belief.heading], via=None)

    def _arrived(self, t: float, belief: Belief) -> list[Action]:
        leg = self._leg
        self._leg = None
        if leg is None or belief.node != leg.node or not self._sure_at_node(belief):
            self._say(t, f"arrived but unsure ({belief.node} p={belief.node_probability():.2f})")
            return self._localise(t, belief, look=True)
        self._discoveries = 0
        pending, self._pending = self._pending, None
        if pending and t - pending[0].t <= self.config.command_memory_s and pending[1].node == belief.node:
            return self._execute(t, pending[1], pending[2], pending[3], pending[0], belief)
        self.state = NavState.READING_SIGN
        self._arrived_heading = leg.heading
        return [Wait(self.config.sign_wait_s)]

    def _reapproach(self, t: float, belief: Belief) -> list[Action]:
        node, (x, y) = belief.node, belief.mean[:2]
        arrivals = [h for h in Heading if self.map.has_approach(node, h)]
        if not arrivals:
            return self._localise(t, belief, look=False)
        heading = min(arrivals, key=lambda h: math.dist((x, y), self.map.approach_point(node, h)))
        self._reapproached = node
        self._say(t, f"no sign in view at {node}: back to its {heading.name} approach to read it")
        return self._drive(t, node, heading, via=None)

    def _leave_node(self, t: float, belief: Belief) -> list[Action]:
        """Sure of the node, no sign of it readable: drive on to the neighbour needing the least turn.

        Arriving there along the corridor, the robot faces that node's sign for
        this side; nothing is executed on the way (no transition).
        """
        node = belief.node
        yaw = belief.mean[2]
        options = [h for h in Heading if self.map.neighbour(node, h) is not None]
        self._gave_up_at = node
        if not options:
            return self._localise(t, belief, look=False)
        if not self._explore_more(t):
            return []
        heading = min(options, key=lambda h: abs(math.remainder(self.map.heading_yaw(h) - yaw, math.tau)))
        nxt = self.map.neighbour(node, heading)
        self._say(t, f"no sign readable at {node}: driving on to {nxt} to read its sign")
        plan = self._drive(t, nxt, heading, via=node)
        self.state = NavState.LOCALISING
        self._leg = None
        return plan

    def _execute(self, t: float, sign: Sign, command: Command, probability: float,
                 reading: Reading, belief: Belief) -> list[Action]:
        self._reapproached = self._gave_up_at = self._arrived_heading = None
        self._approaches = self._explorations = 0
        self._unsure_since = None
        heading = self.map.heading_of_side(sign.side)
        nxt = self.map.next_state(sign.node, heading, command)
        self.transitions.append(Transition(t, sign.node, heading.name, command.value,
                                           nxt[0] if nxt else None, nxt[1].name if nxt else None, probability,
                                           sign.key, reading.t, reading.bearing_rad))
        self._decide(t, "transition", sign.node, heading.name, sign.key, probability, reading)
        if command == Command.STOP:
            return self._stop_in(t, sign.node, belief)
        if nxt is None:
            self._say(t, f"dead end: {command.value} at {sign.node} heading {heading.name} leads nowhere")
            self.state = NavState.DISCOVERY
            self._discoveries += 1
            if self._discoveries >= self.config.max_discoveries:
                self.state = NavState.STOPPED
                self.stop_reason = f"dead end at {sign.node}"
                return []
            return discovery_sequence()
        self._say(t, f"{sign.node}/{heading.name} {command.value} -> {nxt[0]}/{nxt[1].name} (p={probability:.2f})")
        return self._drive(t, nxt[0], nxt[1], via=sign.node)

    def _stop_in(self, t: float, node: str, belief: Belief) -> list[Action]:
        """A STOP ends the mission in its node: from its edge, after the drive in to its centre."""
        self._closing = drive_in(self.map, node, belief, self.config.stop_within_m)
        if self._closing is None:
            return self._stopped(t, node)
        self._say(t, f"STOP read at {node}: driving in to its centre")
        self._leg = self._pending = None
        self.state = NavState.DRIVING
        return [self._closing]

    def _stopped(self, t: float, node: str) -> list[Action]:
        self._closing = None
        self.state = NavState.STOPPED
        self.stop_reason = f"STOP at {node}"
        self._say(t, f"STOP read at {node}: mission complete")
        return []

    def _drive(self, t: float, node: str, heading: Heading, via: str | None) -> list[Action]:
        # a robot facing across a corridor believes itself bound for a node it cannot arrive at with that
        # heading: then the node's centre is the goal
        goal = reading_point(self.map, node, heading, self.config.read_distance_m) \
            if self.map.has_approach(node, heading) else self.map.nodes[node].centre
        failed = [f for f in self._failed_legs.get((node, heading.name, goal), ())
                  if t - f <= self.config.leg_failure_memory_s]
        if len(failed) > self.config.max_leg_failures:
            self._say(t, f"the leg to {node}/{heading.name} failed {len(failed)} times: not again for now; "
                         "gathering evidence elsewhere")
            self._leg = None
            self._gave_up_at = via or node  # where the robot is: on_tick would decide the same again there
            self.state = NavState.LOCALISING
            return [DriveForward(self.config.explore_distance_m)]
        waypoints = ((self.map.nodes[via].centre,) if via else ()) + (goal,)
        self._leg = DriveTo(tuple(waypoints), self.map.heading_yaw(heading), node, heading.name)
        self._pending = self._arrived_heading = None
        self.state = NavState.DRIVING
        return [self._leg]

    def _decide(self, t: float, kind: str, node: str, heading: str | None, sign: str | None, p: float,
                reading: Reading | None = None) -> None:
        self.decisions.append(Decision(t, kind, node, heading, sign, float(p), reading.t if reading else None,
                                       reading.bearing_rad if reading else None))

    def _say(self, t: float, text: str) -> None:
        self.log.append((t, text))

