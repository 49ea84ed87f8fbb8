"""Map files: loading and validating them into a ``MapModel``; a bad map is refused at load with one line.

Every problem names the file, the key path and what is wrong: unknown nodes,
headings or keys (with a suggestion), missing approach points, signs outside
free space, facing a wall or commanding a move that leads nowhere, nodes that
cannot reach the STOP node, tables contradicting the adjacency, and maps too
large to rasterise (the bounds below keep one map file from exhausting a 4 GB
robot computer).
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np

from .angles import wrap
from .config import Node, load_yaml, suggest
from .errors import MapError
from .freespace import Corridor, FreeSpace
from .headings import MOVE_COMMANDS, Command, Heading
from .mapmodel import SIGN_FACING_CHECK_M, IntersectionNode, MapModel, Sign
from .payload import parse_payload

AXES = {"+x": 0.0, "+y": math.pi / 2, "-x": math.pi, "-y": -math.pi / 2}
HEADING_NAMES = [h.name for h in Heading]
BUILTIN_MAPS = ("diem", "grid3", "tee")
# bounds on what one map may ask for (a building floor is far inside them)
MAX_NODES = 200
MAX_SIGNS = 1000
MAX_CORRIDORS = 1000
MAX_POLYGON_POINTS = 2000
MAX_COORDINATE_M = 5000.0
MAX_RASTER_CELLS = 16_000_000  # free-space raster at 0.05 m: e.g. 200 m x 100 m with the margin
MAX_NODE_RADIUS_M = 25.0
SIGN_SIZE_RANGE_M = (0.02, 2.0)
FREE_SPACE_RESOLUTION_M = 0.05
FREE_SPACE_MARGIN_M = 1.0


def resolve_map_path(name_or_path: str | Path) -> Path:
    """A built-in map name (BUILTIN_MAPS: 'diem', 'grid3', 'tee') or a path to a map file."""
    text = str(name_or_path)
    if text in BUILTIN_MAPS:
        return Path(str(resources.files("qrnav_prob.maps").joinpath(f"{text}.yaml")))
    return Path(text)


def load_map(name_or_path: str | Path, *, signs_required: bool = True) -> MapModel:
    """Load and validate a map file; any problem raises MapError with one line. ``signs_required=False``: a
    draft without its ``signs`` yet (what ``qrnav map layout`` places them on)."""
    path = resolve_map_path(name_or_path)
    data = load_yaml(path, MapError)
    return parse_map(data, str(path), signs_required=signs_required)


def parse_map(data, source: str, *, signs_required: bool = True) -> MapModel:
    """A validated MapModel from a map file's parsed YAML (``source`` names the file in errors)."""
    root = Node(data, source, "", MapError)
    keys = ["name", "frame", "arrival_sides", "node_radius_m", "nodes", "adjacency", "corridors"]
    top = root.mapping(required=[*keys, "signs"] if signs_required else keys,
                       optional=["description", "tables", "stop_node", *([] if signs_required else ["signs"])])
    name = top["name"].string()
    north_yaw, frame_id = _frame(top["frame"])
    sides_node = top["arrival_sides"].mapping(required=HEADING_NAMES)
    arrival_sides = {Heading[h]: sides_node[h].string() for h in HEADING_NAMES}
    if len(set(arrival_sides.values())) != 4:
        top["arrival_sides"].fail("each arrival heading needs its own side name")
    node_radius = top["node_radius_m"].number(positive=True)
    if node_radius > MAX_NODE_RADIUS_M:
        top["node_radius_m"].fail(f"{node_radius} m: at most {MAX_NODE_RADIUS_M} m")
    nodes = _nodes(top["nodes"], list(arrival_sides.values()))
    adjacency = _adjacency(top["adjacency"], nodes)
    for (_, h), v in sorted(adjacency.items(), key=lambda kv: (kv[1], int(kv[0][1]))):
        if arrival_sides[h] not in nodes[v].approach:  # every arrival the graph allows needs its approach point
            top["nodes"].child(v).child("approach").fail(
                f"missing approach point '{arrival_sides[h]}' for arriving at {v} heading {h.name}")
    free = _free_space(top["corridors"])
    for n in nodes.values():
        for side, (x, y) in n.approach.items():
            where = top["nodes"].child(n.name).child("approach").child(side)
            if not free.contains(x, y):
                where.fail(f"approach point ({x}, {y}) is outside the corridors' free space")
            if math.hypot(x - n.centre[0], y - n.centre[1]) > node_radius:
                where.fail(f"approach point is {math.hypot(x - n.centre[0], y - n.centre[1]):.2f} m from the "
                           f"centre of {n.name}, beyond node_radius_m={node_radius}")
    stop_node = top["stop_node"].string(list(nodes)) if "stop_node" in top else None
    if stop_node is not None:
        _check_reaches(top["stop_node"], nodes, adjacency, stop_node)
    signs = _signs(top["signs"], nodes, free, arrival_sides, adjacency) if "signs" in top else []
    model = MapModel(name, source, frame_id, north_yaw, arrival_sides, node_radius, nodes, adjacency, free,
                     tuple(signs), stop_node)
    if "tables" in top:
        _check_tables(top["tables"], model)
    return model


def _coordinate(node: Node) -> float:
    v = node.number()
    if abs(v) > MAX_COORDINATE_M:
        node.fail(f"{v} m: coordinates must lie within {MAX_COORDINATE_M:g} m of the origin")
    return v


def _point(node: Node) -> tuple[float, float]:
    a, b = node.sequence(2)
    return _coordinate(a), _coordinate(b)


def _frame(frame_node: Node) -> tuple[float, str]:
    frame = frame_node.mapping(required=["north", "east"], optional=["id"])
    north = frame["north"].string(list(AXES))
    east = frame["east"].string(list(AXES))
    north_yaw = AXES[north]
    if not math.isclose(wrap(north_yaw - math.pi / 2 - AXES[east]), 0.0, abs_tol=1e-9):
        frame["east"].fail(f"EAST must be NORTH turned 90 degrees clockwise; with north {north}, east "
                           f"cannot be {east}")
    return north_yaw, frame["id"].string() if "id" in frame else "map"


def _nodes(nodes_node: Node, side_names: list[str]) -> dict[str, IntersectionNode]:
    items = nodes_node.items()
    if not items:
        nodes_node.fail("a map needs at least one node")
    if len(items) > MAX_NODES:
        nodes_node.fail(f"{len(items)} nodes: at most {MAX_NODES}")
    nodes = {}
    for node_name, nnode in items:
        fields_ = nnode.mapping(required=["centre", "approach"])
        approach = {}
        for side, p in fields_["approach"].items():
            if side not in side_names:
                p.fail(f"unknown approach side '{side}'{suggest(side, side_names)}")
            approach[side] = _point(p)
        nodes[node_name] = IntersectionNode(node_name, _point(fields_["centre"]), approach)
    return nodes


def _adjacency(edges_node: Node, nodes: dict) -> dict[tuple[str, Heading], str]:
    adjacency: dict[tuple[str, Heading], str] = {}
    for edge in edges_node.sequence():
        u_node, h_node, v_node = edge.sequence(3)
        u, v = u_node.string(), v_node.string()
        h = Heading[h_node.string(HEADING_NAMES)]
        for nm, nd in ((u, u_node), (v, v_node)):
            if nm not in nodes:
                nd.fail(f"unknown node '{nm}' in edge{suggest(nm, nodes)}")
        if u == v:
            edge.fail(f"edge from '{u}' to itself")
        for key, target in (((u, h), v), ((v, h.opposite), u)):
            if adjacency.get(key, target) != target:
                edge.fail(f"'{key[0]}' already has neighbour '{adjacency[key]}' to the {key[1].name}, not '{target}'")
            adjacency[key] = target
    return adjacency


def _free_space(corridors_node: Node) -> FreeSpace:
    items = corridors_node.sequence()
    if not items:
        corridors_node.fail("a map needs at least one corridor polygon")
    if len(items) > MAX_CORRIDORS:
        corridors_node.fail(f"{len(items)} corridors: at most {MAX_CORRIDORS}")
    corridors = []
    for i, cnode in enumerate(items):
        cf = cnode.mapping(required=["polygon"], optional=["name"])
        points = cf["polygon"].sequence()
        if not 3 <= len(points) <= MAX_POLYGON_POINTS:
            cf["polygon"].fail(f"a polygon needs 3 to {MAX_POLYGON_POINTS} points, got {len(points)}")
        poly = np.array([_point(p) for p in points], float)
        corridors.append(Corridor(cf["name"].string() if "name" in cf else f"corridor{i}", poly))
    pts = np.concatenate([c.polygon for c in corridors])
    span = pts.max(0) - pts.min(0) + 2 * FREE_SPACE_MARGIN_M
    cells = math.ceil(span[0] / FREE_SPACE_RESOLUTION_M) * math.ceil(span[1] / FREE_SPACE_RESOLUTION_M)
    if cells > MAX_RASTER_CELLS:
        corridors_node.fail(f"the corridors span {span[0]:.0f} m x {span[1]:.0f} m: {cells} cells of "
                            f"{FREE_SPACE_RESOLUTION_M} m, more than the {MAX_RASTER_CELLS} accepted")
    return FreeSpace(corridors, FREE_SPACE_RESOLUTION_M, FREE_SPACE_MARGIN_M)


def _check_reaches(where: Node, nodes: dict, adjacency: dict, stop_node: str) -> None:
    """Every node must reach the STOP node along the corridors (else no sign layout can route it there)."""
    reached, frontier = {stop_node}, [stop_node]
    while frontier:
        n = frontier.pop()
        for h in Heading:
            m = adjacency.get((n, h))
            if m is not None and m not in reached:
                reached.add(m)
                frontier.append(m)
    cut = [n for n in nodes if n not in reached]
    if cut:
        where.fail(f"node(s) {', '.join(cut)} cannot reach the stop node {stop_node} along the adjacency")


def _signs(signs_node: Node, nodes: dict, free: FreeSpace, arrival_sides: dict, adjacency: dict) -> list[Sign]:
    items = signs_node.sequence()
    if len(items) > MAX_SIGNS:
        signs_node.fail(f"{len(items)} signs: at most {MAX_SIGNS}")
    side_names = list(arrival_sides.values())
    heading_of_side = {side: h for h, side in arrival_sides.items()}
    signs, keys = [], set()
    for snode in items:
        sf = snode.mapping(required=["node", "side", "payload", "pose", "size_m"])
        node_name = sf["node"].string()
        if node_name not in nodes:
            sf["node"].fail(f"unknown node '{node_name}'{suggest(node_name, nodes)}")
        side = sf["side"].string(side_names)
        text = sf["payload"].string()
        parsed = parse_payload(text)
        if parsed is None:
            sf["payload"].fail(f"'{text}' is not a sign payload (a command, optionally 'ID:COMMAND')")
        turns = parsed.command.quarter_turns_clockwise
        arrival = heading_of_side[side]
        if turns is not None and (node_name, arrival.turned(turns)) not in adjacency:
            sf["payload"].fail(f"{parsed.command.value} at {node_name} arriving {arrival.name} leads nowhere "
                               f"({node_name} has no neighbour to the {arrival.turned(turns).name})")
        px, py, yaw_node = sf["pose"].sequence(3)
        x, y, yaw_deg = _coordinate(px), _coordinate(py), yaw_node.number()
        yaw = math.radians(yaw_deg)
        if not free.contains(x, y):
            sf["pose"].fail(f"sign at ({x}, {y}) is outside the corridors' free space")
        fx, fy = x + SIGN_FACING_CHECK_M * math.cos(yaw), y + SIGN_FACING_CHECK_M * math.sin(yaw)
        if not free.contains(fx, fy):
            sf["pose"].fail(f"sign at ({x}, {y}) faces a wall (yaw {yaw_deg} deg)")
        size = sf["size_m"].number(positive=True)
        if not SIGN_SIZE_RANGE_M[0] <= size <= SIGN_SIZE_RANGE_M[1]:
            sf["size_m"].fail(f"{size} m: a printed code is {SIGN_SIZE_RANGE_M[0]} to {SIGN_SIZE_RANGE_M[1]} m")
        key = f"{node_name}/{side}"
        if key in keys:
            snode.fail(f"a second sign for {key}")
        keys.add(key)
        signs.append(Sign(key, node_name, side, text, parsed.command, parsed.sign_id, x, y, yaw, size))
    return signs


def _check_tables(tables: Node, model: MapModel) -> None:
    """Explicit tables (heading -> command -> node -> next node or null) must match the derivation."""
    for h_name, by_cmd in tables.mapping(optional=HEADING_NAMES).items():
        h = Heading[h_name]
        for c_name, by_node in by_cmd.mapping(optional=[c.value for c in MOVE_COMMANDS]).items():
            c = Command(c_name)
            for n_name, entry in by_node.items():
                if n_name not in model.nodes:
                    entry.fail(f"unknown node '{n_name}'{suggest(n_name, model.nodes)}")
                listed = None if entry.value in (None, "None", "none") else entry.string()
                derived = model.next_state(n_name, h, c)
                derived_node = derived[0] if derived else None
                if listed != derived_node:
                    entry.fail(f"table says {listed} but the adjacency gives {derived_node} "
                               f"({n_name} heading {h_name}, {c_name})")
