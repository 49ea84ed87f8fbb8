"""Default sign layouts: road signs that route toward a STOP node from everywhere.

Every side a robot can arrive from gets one sign, whose command is the first
step of a shortest route (in legs) from that arrival to the STOP node, so a
robot put down anywhere has a route to follow. Payloads repeat by nature
(many STRAIGHTON), which is what makes a single sighting ambiguous.
"""

from __future__ import annotations

import math

import numpy as np

from .headings import MOVE_COMMANDS, Command, Heading
from .mapmodel import SIGN_FACING_CHECK_M, MapModel

PREFERENCE = (Command.STRAIGHTON, Command.RIGHT, Command.LEFT, Command.GOBACK)  # tie-break order


def route_commands(model: MapModel, stop_node: str) -> dict[tuple[str, Heading], Command]:
    """For each arrival state, the command of a shortest route to ``stop_node``."""
    states = model.arrival_states()
    legs = {s: (0 if s[0] == stop_node else math.inf) for s in states}
    for _ in range(len(states) + 1):  # Bellman-Ford on unit-cost legs
        changed = False
        for s in states:
            if s[0] == stop_node:
                continue
            for c in MOVE_COMMANDS:
                nxt = model.next_state(s[0], s[1], c)
                if nxt is not None and legs.get(nxt, math.inf) + 1 < legs[s]:
                    legs[s] = legs[nxt] + 1
                    changed = True
        if not changed:
            break
    out = {}
    for s in states:
        if s[0] == stop_node:
            out[s] = Command.STOP
            continue
        best = None
        for c in PREFERENCE:
            nxt = model.next_state(s[0], s[1], c)
            if nxt is not None and legs.get(nxt, math.inf) + 1 == legs[s]:
                best = c
                break
        if best is None:
            raise ValueError(f"no route from {s[0]} heading {s[1].name} to {stop_node}")
        out[s] = best
    return out


def place_signs(model: MapModel, commands: dict[tuple[str, Heading], Command], size_m: float = 0.20,
                ahead_m: float = 1.6, lateral_m: float = 0.7, with_ids: bool = False) -> list[dict]:
    """Sign records (as map-file dicts): ahead of each approach point, to one side, facing it."""
    signs = []
    for (node, heading), command in sorted(commands.items(), key=lambda kv: (kv[0][0], int(kv[0][1]))):
        ax, ay = model.approach_point(node, heading)
        yaw = model.heading_yaw(heading)
        fwd = np.array([math.cos(yaw), math.sin(yaw)])
        left = np.array([-fwd[1], fwd[0]])
        chosen = None
        for lat in (lateral_m, -lateral_m, lateral_m / 2, -lateral_m / 2, 0.0):
            for ahead in (ahead_m, ahead_m * 0.8, ahead_m * 1.2):
                p = np.array([ax, ay]) + ahead * fwd + lat * left
                face = math.atan2(ay - p[1], ax - p[0])
                front = p + SIGN_FACING_CHECK_M * np.array([math.cos(face), math.sin(face)])
                margin = p + 0.25 * left * np.sign(lat) if lat else p
                if model.free.contains(*p) and model.free.contains(*front) and model.free.contains(*margin):
                    chosen = (p, face)
                    break
            if chosen:
                break
        if chosen is None:
            raise ValueError(f"no free place for the sign of {node}/{model.arrival_sides[heading]}")
        p, face = chosen
        payload = f"{node}:{command.value}" if with_ids else command.value
        signs.append({"node": node, "side": model.arrival_sides[heading], "payload": payload,
                      "pose": [round(float(p[0]), 3), round(float(p[1]), 3), round(math.degrees(face), 2)],
                      "size_m": size_m})
    return signs
