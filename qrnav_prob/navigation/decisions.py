"""What the navigator decides with: its configuration, its states, the records of its decisions, which sign
a reading is.

A sign's outcome is what obeying it does (the next (node, heading) through the tables, STOP at its node, or a
dead end); the navigator sums an association's mass over signs with the same outcome, so that reading one of
several signs that all lead the same way is a sure reading.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import NamedTuple

from ..headings import Command
from ..mapmodel import MapModel, Sign
from ..records import SignAssociation
from ..settings import Settings, param, section
from .evidence import EvidencePolicyConfig

POLICIES = ("active", "passive")


class NavState(enum.Enum):
    LOCALISING = "LOCALISING"
    READING_SIGN = "READING_SIGN"
    DISCOVERY = "DISCOVERY"
    APPROACHING = "APPROACHING"
    DRIVING = "DRIVING"
    KIDNAPPED = "KIDNAPPED"
    STOPPED = "STOPPED"
    FAILED = "FAILED"


@dataclass(frozen=True)
class NavigatorConfig(Settings):
    confidence_threshold: float = param(0.97, "act on the belief only at or above this probability", lo=0.5,
                                        hi=1.0, lo_open=True, live=True)
    transition_threshold: float = param(0.99, "execute a sign's command only at or above this probability of its "
                                              "outcome (never below confidence_threshold)", lo=0.5, hi=1.0,
                                        lo_open=True, live=True)
    sign_wait_s: float = param(1.5, "at an intersection, wait this long for its sign before discovery", unit="s",
                               lo=0.0, hi=60.0)
    max_discoveries: int = param(2, "discovery routines at one intersection before moving on", lo=1, hi=20)
    explore_distance_m: float = param(10.0, "drive this far ahead (or to a wall) when the belief is not sure",
                                      unit="m", lo=0.0, lo_open=True, hi=100.0)
    lead_probability: float = param(0.5, "unsure but above this: drive on to the node ahead (never a transition)",
                                    lo=0.0, hi=1.0)
    max_explorations: int = param(15, "evidence-gathering rounds before the mission fails", lo=1, hi=1000)
    command_memory_s: float = param(8.0, "a sign read on the way in is used on arrival if this recent", unit="s",
                                    lo=0.0, hi=600.0)
    approach_standoff_m: float = param(1.0, "a sign read from afar: drive up to this distance from it", unit="m",
                                       lo=0.0, lo_open=True, hi=10.0)
    read_distance_m: float = param(0.0, "a leg ends this close to the sign of its arrival where the map's approach "
                                        "point is farther (0: the camera profile's confident range)", unit="m",
                                   lo=0.0, hi=100.0)
    stop_within_m: float = param(1.5, "a STOP ends within this distance of its node's centre: from farther, "
                                      "the robot drives in first", unit="m", lo=0.0, hi=100.0)
    max_approaches: int = param(2, "approaches before a sure sign is obeyed from where the robot is", lo=0, hi=20)
    max_leg_failures: int = param(1, "a leg whose goal failed is issued again at most this many times", lo=0,
                                  hi=10)
    leg_failure_memory_s: float = param(300.0, "... within this long (a person in the way moves on)", unit="s",
                                        lo=0.0)
    policy: str = param("active", "how to gather evidence while unsure: active (the look or drive that splits "
                                  "the hypotheses fastest) or passive (look around, drive on)", choices=POLICIES)
    localise_budget_s: float = param(600.0, "active policy: give up after this long unsure (the passive one "
                                            "counts max_explorations rounds)", unit="s", lo=1.0)
    evidence: EvidencePolicyConfig = section(EvidencePolicyConfig, "the active evidence policy")


class Reading(NamedTuple):
    """The sighting a decision rests on: when it was read and its bearing (a frame can hold two equal payloads)."""

    t: float
    bearing_rad: float


@dataclass
class Transition:
    """A sign's command executed: at ``node`` arriving ``heading`` (the side of the sign acted on)."""

    t: float
    node: str
    heading: str
    command: str
    next_node: str | None
    next_heading: str | None
    probability: float
    sign: str | None = None  # the map sign acted on (its key)
    reading_t: float | None = None  # when the sighting that decided it was read
    reading_bearing: float | None = None  # and where it was in the frame (rad, left positive)


@dataclass
class Decision:
    """Something the navigator did because the belief was sure: what it was sure of, and how sure.

    kind: "transition" (a sign's command, STOP included), "at_node" (sure of the node: reads its sign there),
    "drive_on" (sure of the (node, heading) between nodes), "approach" (sure of the sign read from afar).
    """

    t: float
    kind: str
    node: str
    heading: str | None
    sign: str | None
    probability: float
    reading_t: float | None = None
    reading_bearing: float | None = None


def outcome(model: MapModel, sign: Sign) -> tuple:
    """What obeying the sign does: ("STOP", node), the next (node, heading), or ("dead end", node, side)."""
    if sign.command == Command.STOP:
        return ("STOP", sign.node)
    heading = model.heading_of_side(sign.side)
    return model.next_state(sign.node, heading, sign.command) or ("dead end", sign.node, sign.side)


def sure_reading(model: MapModel, signs: SignAssociation, command: Command,
                 threshold: float) -> tuple[Sign, float, float] | None:
    """(most likely sign, P(outcome), P(outcome, read at its node)) of the likeliest outcome, if it reaches
    ``threshold``."""
    mass: dict[tuple, list[float]] = {}
    best: dict[tuple, tuple[Sign, float]] = {}
    for k, p in signs.probability.items():
        sign = model.signs[k]
        if sign.command != command:
            continue
        key = outcome(model, sign)
        total = mass.setdefault(key, [0.0, 0.0])
        total[0] += p
        total[1] += signs.at_node.get(k, 0.0)
        if key not in best or p > best[key][1]:
            best[key] = (sign, p)
    if not mass:
        return None
    key = max(mass, key=lambda k: mass[k][0])
    if mass[key][0] < threshold:
        return None
    return best[key][0], mass[key][0], mass[key][1]
