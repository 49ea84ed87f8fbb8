"""Scoring a trial against the truth: transitions, decisions, relocalisation, calibration.

- A transition (a sign's command executed, STOP included) is right when its
  outcome (the next node and heading, or STOP at a node) is the outcome of
  the sign the camera truly read: which map sign the deciding sighting came
  from (the simulated camera knows). Reading the right command at the wrong
  node, or the right node from the wrong side, is wrong.
- A decision taken because the belief was sure (a transition, "at node X",
  "drive on from X/H", "approach sign S") is right when what it was sure of is
  the truth. A put-down is relocalised at its first right decision; a wrong
  first decision leaves it unrelocalised.
- Calibration: at each tick after a put-down, the belief's probability of its
  top (node, heading) and whether that was the truth; at each sighting, the
  probability of the outcome the association names most, and whether it was
  the true sign's. Bins of 0.1, finer from 0.9 (0.95, 0.97, 0.99): where the
  navigator acts.
- Success: the navigator stopped on a STOP sign it truly read (the scorer's
  check of that transition), truly within the radius of that sign's node,
  with no wrong transition. (Where the signs lead from a pose, ``oracle_route``,
  is reported beside it; with several STOP nodes it depends on what is read.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qrnav_prob.headings import Command, Heading
from qrnav_prob.mapmodel import MapModel

BIN_EDGES = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.97, 0.99, 1.0])  # finer where it acts
BINS = len(BIN_EDGES) - 1


def true_state(model: MapModel, pose) -> tuple[str, Heading] | None:
    s = int(model.state_index(*np.asarray(pose, float)[:, None])[0])
    return model.state_name(s) if s >= 0 else None


def sign_outcome(model: MapModel, sign) -> tuple:
    """What obeying a sign does: ("STOP", node), the next (node, heading), or a dead end."""
    if sign.command == Command.STOP:
        return ("STOP", sign.node)
    heading = model.heading_of_side(sign.side)
    nxt = model.next_state(sign.node, heading, sign.command)
    return (nxt[0], nxt[1].name) if nxt else ("dead end", sign.node, sign.side)


def oracle_route(model: MapModel, pose) -> tuple[str, float]:
    """Where following the signs correctly from this true pose ends, and the route's length [m] (approach to
    approach through node centres, from the pose itself).

    From a state whose arrival side has no sign (put down facing across a corridor, say), the robot will read
    another sign of that node: the route of the first of its signs that ends on a STOP counts.
    """
    state = true_state(model, pose)
    if state is None:
        return model.stop_node, 0.0
    node, heading = state
    starts = [heading] + [h for h in Heading if h != heading]
    for h in starts:
        if not any(g.node == node and g.side == model.arrival_sides[h] for g in model.signs):
            continue
        end, length, stopped = _follow(model, node, h, (float(pose[0]), float(pose[1])))
        if stopped:
            return end, length
    return model.stop_node, 0.0


def _follow(model: MapModel, node: str, heading: Heading, here) -> tuple[str, float, bool]:
    length = 0.0
    if model.has_approach(node, heading):
        length += math.dist(here, model.approach_point(node, heading))
        here = model.approach_point(node, heading)
    for _ in range(4 * len(model.nodes)):
        sign = next((g for g in model.signs if g.node == node and g.side == model.arrival_sides[heading]), None)
        if sign is None:
            return node, length, False
        if sign.command == Command.STOP:
            return node, length, True
        nxt = model.next_state(node, heading, sign.command)
        if nxt is None:
            return node, length, False
        centre = model.nodes[node].centre
        goal = model.approach_point(*nxt) if model.has_approach(*nxt) else model.nodes[nxt[0]].centre
        length += math.dist(here, centre) + math.dist(centre, goal)
        node, heading, here = nxt[0], nxt[1], goal
    return node, length, False


@dataclass
class PutDownRecord:
    t: float
    pose: list
    oracle_node: str
    route_m: float
    distance0: float
    first_sighting_s: float | None = None
    relocalise_s: float | None = None
    relocalise_m: float | None = None
    first_decision_right: bool | None = None


@dataclass
class Scorer:
    model: MapModel
    threshold: float
    put_downs: list[PutDownRecord] = field(default_factory=list)
    readings: dict = field(default_factory=dict)  # stamp -> [(payload, true sign index, bearing)]
    transitions: int = 0
    wrong_transitions: int = 0
    wrong_node_transitions: int = 0
    decisions: int = 0
    wrong_decisions: int = 0
    sure_decisions: int = 0  # taken at p >= threshold
    sure_right: int = 0
    state_bins: np.ndarray = field(default_factory=lambda: np.zeros((BINS, 3)))  # n, sum p, sum right
    sign_bins: np.ndarray = field(default_factory=lambda: np.zeros((BINS, 3)))
    stop: tuple[str, bool] | None = None  # the STOP executed: its node, and whether the sign truly read was it
    _seen_transitions: int = 0
    _seen_decisions: int = 0

    # -- events -------------------------------------------------------------------------------------
    def put_down(self, t: float, pose, distance: float) -> PutDownRecord:
        node, length = oracle_route(self.model, pose)
        rec = PutDownRecord(t, [round(float(v), 3) for v in pose], node, round(length, 2), distance)
        self.put_downs.append(rec)
        return rec

    def frame(self, t: float, readings) -> None:
        if readings:
            self.readings[t] = [(r.sighting.payload, r.sign, r.sighting.bearing_rad) for r in readings]
            if len(self.readings) > 4000:  # keep the recent ones: decisions refer to the last seconds
                for key in list(self.readings)[:2000]:
                    del self.readings[key]
            if self.put_downs and self.put_downs[-1].first_sighting_s is None:
                self.put_downs[-1].first_sighting_s = round(t - self.put_downs[-1].t, 2)

    def association(self, signs, true_sign: int, outcome_of) -> None:
        """One sighting's sign association against the sign truly read (calibration of what it acts on)."""
        mass: dict = {}
        for k, p in signs.probability.items():
            key = outcome_of(self.model.signs[k])
            mass[key] = mass.get(key, 0.0) + p
        if not mass:
            return
        key = max(mass, key=mass.get)
        _add(self.sign_bins, mass[key], key == outcome_of(self.model.signs[true_sign]))

    def tick(self, belief, pose, lifted: bool) -> None:
        if not self.put_downs or lifted:
            return
        truth = true_state(self.model, pose)
        right = truth is not None and (belief.node, belief.heading) == (truth[0], truth[1].name)
        _add(self.state_bins, belief.probability, right)

    def navigator(self, nav, t: float, pose, distance: float) -> None:
        """Score the transitions and decisions the navigator made since the last call."""
        for tr in nav.transitions[self._seen_transitions:]:
            self.transitions += 1
            right, right_node = self._transition_right(tr, pose)
            self.wrong_transitions += not right
            self.wrong_node_transitions += not right_node
            if tr.command == "STOP":
                self.stop = (tr.node, right)
        self._seen_transitions = len(nav.transitions)
        for d in getattr(nav, "decisions", [])[self._seen_decisions:]:
            right = self._decision_right(d, pose)
            self.decisions += 1
            self.wrong_decisions += not right
            if d.probability >= self.threshold:
                self.sure_decisions += 1
                self.sure_right += right
            rec = self.put_downs[-1] if self.put_downs else None
            if rec is not None and rec.first_decision_right is None and d.t >= rec.t:
                rec.first_decision_right = right
                if right:
                    rec.relocalise_s = round(d.t - rec.t, 2)
                    rec.relocalise_m = round(distance - rec.distance0, 2)
        self._seen_decisions = len(getattr(nav, "decisions", []))

    def success(self, stopped_at_a_stop: bool, end_pose) -> bool:
        """A mission succeeds when the navigator executed a STOP that truly was a STOP sign's reading, ended
        within that node's radius, and made no wrong transition on the way."""
        if not stopped_at_a_stop or self.stop is None:
            return False
        node, right = self.stop
        at_end = math.dist(end_pose[:2], self.model.nodes[node].centre) <= self.model.node_radius_m
        return bool(right and at_end and self.wrong_transitions == 0)

    # -- truth ----------------------------------------------------------------------------------------
    def _true_sign(self, read_at: float | None, bearing: float | None, command: str) -> int | None:
        """The map sign truly read by the sighting that decided: at its stamp, the reading of that command
        nearest its bearing (a frame can hold two signs with one payload); else the latest with that command."""
        payloads = [s.payload for s in self.model.signs]
        if read_at is not None and read_at in self.readings:
            same = [(abs(b - bearing) if bearing is not None else 0.0, sign)
                    for _, sign, b in self.readings[read_at] if self.model.signs[sign].command.value == command]
            if same:
                return min(same)[1]
        for stamp in sorted(self.readings, reverse=True):
            if read_at is not None and stamp > read_at:
                continue
            for payload, sign, _ in self.readings[stamp]:
                if payload in payloads and self.model.signs[sign].command.value == command:
                    return sign
        return None

    def _transition_right(self, tr, pose) -> tuple[bool, bool]:
        truth = true_state(self.model, pose)
        right_node = truth is not None and truth[0] == tr.node
        believed = next((s for s in self.model.signs if s.key == tr.sign), None)
        true_sign = self._true_sign(tr.reading_t, tr.reading_bearing, tr.command)
        if believed is None or true_sign is None:  # nothing to compare the sign with: the node decides
            return right_node, right_node
        return sign_outcome(self.model, believed) == sign_outcome(self.model, self.model.signs[true_sign]), right_node

    def _decision_right(self, d, pose) -> bool:
        truth = true_state(self.model, pose)
        if d.kind in ("transition", "approach"):
            believed = next((s for s in self.model.signs if s.key == d.sign), None)
            command = believed.command.value if believed is not None else ""
            true_sign = self._true_sign(d.reading_t, d.reading_bearing, command)
            if believed is not None and true_sign is not None:
                return sign_outcome(self.model, believed) == sign_outcome(self.model, self.model.signs[true_sign])
            return truth is not None and truth[0] == d.node
        if d.kind == "at_node":  # its probability is of the node (any heading): that is what is judged
            return truth is not None and truth[0] == d.node
        return truth is not None and (truth[0], truth[1].name) == (d.node, d.heading)

    # -- the row ----------------------------------------------------------------------------------------
    def row(self) -> dict:
        first = self.put_downs[0] if self.put_downs else None
        return {
            "transitions": self.transitions, "wrong_transitions": self.wrong_transitions,
            "wrong_node_transitions": self.wrong_node_transitions,
            "decisions": self.decisions, "wrong_decisions": self.wrong_decisions,
            "sure_decisions": self.sure_decisions, "sure_decisions_right": self.sure_right,
            "first_sighting_s": first.first_sighting_s if first else None,
            "relocalise_s": first.relocalise_s if first else None,
            "relocalise_m": first.relocalise_m if first else None,
            "put_downs": [vars(p) | {"distance0": round(p.distance0, 2)} for p in self.put_downs],
            "calibration_state_bins": self.state_bins.round(4).tolist(),
            "calibration_sign_bins": self.sign_bins.round(4).tolist(),
        }


def _add(bins: np.ndarray, p: float, right: bool) -> None:
    b = min(int(np.searchsorted(BIN_EDGES, p, side="right")) - 1, BINS - 1)
    bins[max(b, 0)] += (1.0, p, float(right))


def expected_calibration_error(bins: np.ndarray) -> float | None:
    """ECE of summed (n, sum p, sum right) bins: sum over bins of n/N |mean p - accuracy|."""
    bins = np.asarray(bins, float)
    n = bins[:, 0].sum()
    if n == 0:
        return None
    ok = bins[:, 0] > 0
    return float((np.abs(bins[ok, 1] - bins[ok, 2])).sum() / n)
