"""Where the navigator's legs end, and which sign an arrival obeys."""

from __future__ import annotations

import math

from ..headings import Heading
from ..mapmodel import MapModel, Sign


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


def meant_for(model: MapModel, sign: Sign, heading: str | None) -> bool:
    """Whether ``sign`` is the one a robot arriving with ``heading`` obeys (any sign when it is None)."""
    return heading is None or model.heading_of_side(sign.side).name == heading
