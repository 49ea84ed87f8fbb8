"""Where the navigator's legs end, and which sign an arrival obeys."""

from __future__ import annotations

import math

from ..headings import Heading
from ..mapmodel import MapModel, Sign
from ..records import Belief
from .actions import DriveTo


def reading_point(model: MapModel, node: str, heading: Heading, read_distance_m: float) -> tuple[float, float]:
    """Where a leg to (node, heading) ends: the map's approach point, or nearer the sign arriving robots face
    there, on the line to it, when the camera reads only closer than the approach point is (a short-range
    profile: the stock 250x250 preview reads 90% of frames to ~1 m at 45 deg, the signs stand 1.75 m away)."""
    x, y = model.approach_point(node, heading)
    side = model.arrival_sides[heading]
    sign = next((s for s in model.signs if s.node == node and s.side == side), None)
    if sign is None or read_distance_m <= 0:
        return x, y
    d = math.hypot(x - sign.x, y - sign.y)
    if d <= read_distance_m:
        return x, y
    k = read_distance_m / d
    nearer = (sign.x + (x - sign.x) * k, sign.y + (y - sign.y) * k)
    return nearer if model.free.contains_point(*nearer) else (x, y)


def drive_in(model: MapModel, node: str, belief: Belief, within_m: float) -> DriveTo | None:
    """The drive in to ``node``'s centre that ends a mission at its STOP, when the belief has the robot farther
    than ``within_m`` from it (the approach points of a map can lie near the node's edge, and a sign is read from
    afar); None when near enough, or the centre is not free."""
    (cx, cy), (x, y) = model.nodes[node].centre, belief.mean[:2]
    if math.hypot(cx - x, cy - y) <= within_m or not model.free.contains_point(cx, cy):
        return None
    return DriveTo(((cx, cy),), math.atan2(cy - y, cx - x), node, belief.heading)


def meant_for(model: MapModel, sign: Sign, heading: str | None) -> bool:
    """Whether ``sign`` is the one a robot arriving with ``heading`` obeys (any sign when it is None)."""
    return heading is None or model.heading_of_side(sign.side).name == heading
