"""The map: intersections, approach points, adjacency, corridors and QR signs.

A map file declares its own frame (which axis is NORTH, which is EAST), the
ladder-like adjacency by cardinal direction, where a robot stops when it
arrives at a node with each heading (its *approach point*), the corridors as
free-space polygons, and the signs as landmarks with known poses.

The transition tables are derived, never typed: a command turns the heading
(STRAIGHTON 0, RIGHT +90 clockwise, GOBACK 180, LEFT -90) and the next node is
the neighbour in the new heading. A map may list explicit tables; they must
agree with the derivation.

``(node, heading)`` of a pose (what the estimators report, what the navigator
acts on): within ``node_radius_m`` of an intersection centre, that
intersection; elsewhere, the intersection the robot reaches next going forward
along the corridor it is in, or the nearer end of that corridor when it faces
across it. The heading is the cardinal heading nearest to the yaw.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .config import Node, load_yaml
from .errors import MapError
from .freespace import Corridor, FreeSpace
from .headings import MOVE_COMMANDS, Command, Heading, wrap_angle

AXES = {"+x": 0.0, "+y": math.pi / 2, "-x": math.pi, "-y": -math.pi / 2}
HEADING_NAMES = [h.name for h in Heading]
COMMAND_NAMES = [c.value for c in Command]
SIGN_FACING_CHECK_M = 0.3  # a sign must have this much free space in front of it
BUILTIN_MAPS = ("diem", "grid3")


@dataclass(frozen=True)
class IntersectionNode:
    name: str
    centre: tuple[float, float]
    approach: dict[str, tuple[float, float]]  # side name -> point


@dataclass(frozen=True)
class Sign:
    """A printed QR road sign: a landmark with a known pose."""

    key: str  # unique, e.g. "C/DOWN"
    node: str
    side: str  # the approach side whose arriving robots it faces
    payload: str  # the text printed in the code
    command: Command
    sign_id: str | None  # id carried in the payload (e.g. "C" in "C:LEFT"), if any
    x: float
    y: float
    yaw: float  # direction the printed face points to, map frame [rad]
    size_m: float  # printed side of the code


@dataclass
class MapModel:
    name: str
    source: str
    frame_id: str
    north_yaw: float
    arrival_sides: dict[Heading, str]
    node_radius_m: float
    nodes: dict[str, IntersectionNode]
    adjacency: dict[tuple[str, Heading], str]
    free: FreeSpace
    signs: tuple[Sign, ...]
    stop_node: str | None = None
    node_names: list[str] = field(init=False)
    _labels: np.ndarray = field(init=False, repr=False)
    _labels_flat: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.node_names = list(self.nodes)
        self._labels = self._build_labels()
        self._labels_flat = self._labels.ravel()

    # -- frame -----------------------------------------------------------------------
    def heading_yaw(self, heading: Heading) -> float:
        """Map-frame yaw of a cardinal heading (clockwise = decreasing yaw)."""
        return wrap_angle(self.north_yaw - int(heading) * math.pi / 2)

    def heading_of_yaw(self, yaw) -> np.ndarray:
        """Index (0..3, clockwise from NORTH) of the cardinal heading nearest each yaw."""
        k = np.floor((self.north_yaw - np.asarray(yaw, float)) * (2.0 / math.pi) + 0.5).astype(np.int64)
        return k & 3  # two's complement: -1 & 3 == 3

    # -- graph -----------------------------------------------------------------------
    def neighbour(self, node: str, heading: Heading) -> str | None:
        return self.adjacency.get((node, Heading(heading)))

    def next_state(self, node: str, heading: Heading, command: Command) -> tuple[str, Heading] | None:
        """Where (node, heading, command) leads: the next node and arrival heading, or None."""
        turns = Command(command).quarter_turns_clockwise
        if turns is None:
            return None
        new_heading = Heading(heading).turned(turns)
        nxt = self.neighbour(node, new_heading)
        return None if nxt is None else (nxt, new_heading)

    def approach_point(self, node: str, arrival: Heading) -> tuple[float, float]:
        """Where a robot arriving at ``node`` with heading ``arrival`` stops."""
        return self.nodes[node].approach[self.arrival_sides[Heading(arrival)]]

    def heading_of_side(self, side: str) -> Heading:
        """The arrival heading whose approach side is ``side`` (a sign on that side faces robots arriving so)."""
        return next(h for h, name in self.arrival_sides.items() if name == side)

    def has_approach(self, node: str, arrival: Heading) -> bool:
        return self.arrival_sides[Heading(arrival)] in self.nodes[node].approach

    def arrival_states(self) -> list[tuple[str, Heading]]:
        """Every (node, heading) a robot can arrive in, by the adjacency."""
        return sorted({(v, h) for (_, h), v in self.adjacency.items()}, key=lambda s: (s[0], int(s[1])))

    def transition_table(self) -> dict[Heading, dict[Command, dict[str, str | None]]]:
        """The per-heading tables: heading -> command -> node -> next node (or None)."""
        return {
            h: {
                c: {n: (s[0] if (s := self.next_state(n, h, c)) else None) for n in self.nodes}
                for c in MOVE_COMMANDS
            }
            for h in Heading
        }

    def signs_for(self, command: Command, sign_id: str | None = None) -> list[Sign]:
        return [s for s in self.signs if s.command == command and (sign_id is None or s.sign_id == sign_id)]

    # -- (node, heading) of poses -----------------------------------------------------
    @property
    def n_states(self) -> int:
        return 4 * len(self.node_names)

    @functools.cached_property
    def state_names(self) -> tuple[str, ...]:
        """'C/NORTH' per state index (node_index * 4 + heading)."""
        return tuple(f"{n}/{Heading(h).name}" for n in self.node_names for h in range(4))

    def state_index(self, x, y, yaw) -> np.ndarray:
        """Vectorised (node, heading) state index = node_index * 4 + heading; -1 outside free space."""
        h = self.heading_of_yaw(yaw)
        flat = self.free.flat_index(np.asarray(x, float), np.asarray(y, float))
        node = np.take(self._labels_flat, flat + h * (self.free.width * self.free.height))
        return np.where(node >= 0, node * 4 + h, -1)

    def state_name(self, index: int) -> tuple[str, Heading]:
        return self.node_names[index // 4], Heading(index % 4)

    def state_number(self, node: str, heading: Heading) -> int:
        """The index of (node, heading) in a belief's distribution (inverse of ``state_name``)."""
        return self.node_names.index(node) * 4 + int(heading)

    def _build_labels(self) -> np.ndarray:
        """(4, H, W) node index of a pose in each cell with each heading (-1: not free)."""
        free = self.free
        iy, ix = np.nonzero(free.raster)
        cx, cy = free.cell_centres(ix, iy)
        centres = np.array([self.nodes[n].centre for n in self.node_names])
        d_node = np.hypot(cx[:, None] - centres[None, :, 0], cy[:, None] - centres[None, :, 1])
        nearest_node = d_node.argmin(1)
        in_zone = d_node.min(1) <= self.node_radius_m
        # edges once each, as (u, v, heading u->v)
        edges = [(u, v, h) for (u, h), v in self.adjacency.items() if h in (Heading.NORTH, Heading.EAST)]
        labels = np.full((4, free.height, free.width), -1, np.int32)
        per_heading = np.repeat(nearest_node[None, :], 4, 0)
        if edges:
            idx = {n: i for i, n in enumerate(self.node_names)}
            a = np.array([self.nodes[u].centre for u, _, _ in edges])
            b = np.array([self.nodes[v].centre for _, v, _ in edges])
            ab = b - a
            t = ((cx[:, None] - a[None, :, 0]) * ab[None, :, 0] + (cy[:, None] - a[None, :, 1]) * ab[None, :, 1])
            t = np.clip(t / (ab**2).sum(1)[None, :], 0.0, 1.0)
            px = a[None, :, 0] + t * ab[None, :, 0]
            py = a[None, :, 1] + t * ab[None, :, 1]
            e = np.hypot(cx[:, None] - px, cy[:, None] - py).argmin(1)
            u_idx = np.array([idx[u] for u, _, _ in edges])[e]
            v_idx = np.array([idx[v] for _, v, _ in edges])[e]
            h_uv = np.array([int(h) for _, _, h in edges])[e]
            t_e = t[np.arange(len(e)), e]
            nearer = np.where(t_e < 0.5, u_idx, v_idx)
            for h in range(4):
                along = h_uv == h
                against = h_uv == (h + 2) % 4
                per_heading[h] = np.where(along, v_idx, np.where(against, u_idx, nearer))
        per_heading = np.where(in_zone[None, :], nearest_node[None, :], per_heading)
        labels[:, iy, ix] = per_heading
        return labels


# --------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------


def resolve_map_path(name_or_path: str | Path) -> Path:
    """A built-in map name ('diem', 'grid3') or a path to a map file."""
    text = str(name_or_path)
    if text in BUILTIN_MAPS:
        return Path(str(resources.files("qrnav_prob.maps").joinpath(f"{text}.yaml")))
    return Path(text)


def load_map(name_or_path: str | Path) -> MapModel:
    """Load and validate a map file; any problem raises MapError with one line."""
    path = resolve_map_path(name_or_path)
    data = load_yaml(path, MapError)
    return parse_map(data, str(path))


def parse_map(data, source: str) -> MapModel:
    root = Node(data, source, "", MapError)
    top = root.mapping(
        required=["name", "frame", "arrival_sides", "node_radius_m", "nodes", "adjacency", "corridors", "signs"],
        optional=["description", "tables", "stop_node"],
    )
    name = top["name"].string()

    frame = top["frame"].mapping(required=["north", "east"], optional=["id"])
    north = frame["north"].string(list(AXES))
    east = frame["east"].string(list(AXES))
    north_yaw = AXES[north]
    if not math.isclose(wrap_angle(north_yaw - math.pi / 2 - AXES[east]), 0.0, abs_tol=1e-9):
        frame["east"].fail(f"EAST must be NORTH turned 90 degrees clockwise; with north {north}, east "
                           f"cannot be {east}")
    frame_id = frame["id"].string() if "id" in frame else "map"

    sides_node = top["arrival_sides"].mapping(required=HEADING_NAMES)
    arrival_sides = {Heading[h]: sides_node[h].string() for h in HEADING_NAMES}
    if len(set(arrival_sides.values())) != 4:
        top["arrival_sides"].fail("each arrival heading needs its own side name")
    side_names = list(arrival_sides.values())
    node_radius = top["node_radius_m"].number(positive=True)

    nodes: dict[str, IntersectionNode] = {}
    for node_name, nnode in top["nodes"].items():
        fields_ = nnode.mapping(required=["centre", "approach"])
        approach = {side: p.point() for side, p in fields_["approach"].items()}
        for side, p in fields_["approach"].items():
            if side not in side_names:
                p.fail(f"unknown approach side '{side}'{_sugg(side, side_names)}")
        nodes[node_name] = IntersectionNode(node_name, fields_["centre"].point(), approach)
    if not nodes:
        top["nodes"].fail("a map needs at least one node")

    adjacency: dict[tuple[str, Heading], str] = {}
    for edge in top["adjacency"].sequence():
        u_node, h_node, v_node = edge.sequence(3)
        u, v = u_node.string(), v_node.string()
        h = Heading[h_node.string(HEADING_NAMES)]
        for nm, nd in ((u, u_node), (v, v_node)):
            if nm not in nodes:
                nd.fail(f"unknown node '{nm}' in edge{_sugg(nm, nodes)}")
        if u == v:
            edge.fail(f"edge from '{u}' to itself")
        for key, target in (((u, h), v), ((v, h.opposite), u)):
            if adjacency.get(key, target) != target:
                edge.fail(f"'{key[0]}' already has neighbour '{adjacency[key]}' to the {key[1].name}, not '{target}'")
            adjacency[key] = target

    # every arrival the graph allows needs its approach point
    for (_, h), v in sorted(adjacency.items(), key=lambda kv: (kv[1], int(kv[0][1]))):
        side = arrival_sides[h]
        if side not in nodes[v].approach:
            top["nodes"].child(v).child("approach").fail(
                f"missing approach point '{side}' for arriving at {v} heading {h.name}")

    corridors = []
    for i, cnode in enumerate(top["corridors"].sequence()):
        cf = cnode.mapping(required=["polygon"], optional=["name"])
        poly = np.array([p.point() for p in cf["polygon"].sequence()], float)
        if len(poly) < 3:
            cf["polygon"].fail("a polygon needs at least 3 points")
        corridors.append(Corridor(cf["name"].string() if "name" in cf else f"corridor{i}", poly))
    if not corridors:
        top["corridors"].fail("a map needs at least one corridor polygon")
    free = FreeSpace(corridors)

    for n in nodes.values():
        for side, (x, y) in n.approach.items():
            where = top["nodes"].child(n.name).child("approach").child(side)
            if not free.contains(x, y):
                where.fail(f"approach point ({x}, {y}) is outside the corridors' free space")
            if math.hypot(x - n.centre[0], y - n.centre[1]) > node_radius:
                where.fail(f"approach point is {math.hypot(x - n.centre[0], y - n.centre[1]):.2f} m from the "
                           f"centre of {n.name}, beyond node_radius_m={node_radius}")

    from .perception.payload import parse_payload  # local: payload grammar lives with perception

    signs = []
    keys = set()
    for snode in top["signs"].sequence():
        sf = snode.mapping(required=["node", "side", "payload", "pose", "size_m"])
        node_name = sf["node"].string()
        if node_name not in nodes:
            sf["node"].fail(f"unknown node '{node_name}'{_sugg(node_name, nodes)}")
        side = sf["side"].string(side_names)
        text = sf["payload"].string()
        parsed = parse_payload(text)
        if parsed is None:
            sf["payload"].fail(f"'{text}' is not a sign payload (a command, optionally 'ID:COMMAND')")
        px, py, yaw_node = sf["pose"].sequence(3)
        x, y, yaw_deg = px.number(), py.number(), yaw_node.number()
        yaw = math.radians(yaw_deg)
        if not free.contains(x, y):
            sf["pose"].fail(f"sign at ({x}, {y}) is outside the corridors' free space")
        fx, fy = x + SIGN_FACING_CHECK_M * math.cos(yaw), y + SIGN_FACING_CHECK_M * math.sin(yaw)
        if not free.contains(fx, fy):
            sf["pose"].fail(f"sign at ({x}, {y}) faces a wall (yaw {yaw_deg} deg)")
        key = f"{node_name}/{side}"
        if key in keys:
            snode.fail(f"a second sign for {key}")
        keys.add(key)
        signs.append(Sign(key, node_name, side, text, parsed.command, parsed.sign_id, x, y, yaw,
                          sf["size_m"].number(positive=True)))

    stop_node = None
    if "stop_node" in top:
        stop_node = top["stop_node"].string(list(nodes))

    model = MapModel(name, source, frame_id, north_yaw, arrival_sides, node_radius, nodes, adjacency, free,
                     tuple(signs), stop_node)
    if "tables" in top:
        _check_tables(top["tables"], model)
    return model


def _check_tables(tables: Node, model: MapModel) -> None:
    """Explicit tables (heading -> command -> node -> next node or null) must match the derivation."""
    for h_name, by_cmd in tables.mapping(optional=HEADING_NAMES).items():
        h = Heading[h_name]
        for c_name, by_node in by_cmd.mapping(optional=[c.value for c in MOVE_COMMANDS]).items():
            c = Command(c_name)
            for n_name, entry in by_node.items():
                if n_name not in model.nodes:
                    entry.fail(f"unknown node '{n_name}'{_sugg(n_name, model.nodes)}")
                listed = None if entry.value in (None, "None", "none") else entry.string()
                derived = model.next_state(n_name, h, c)
                derived_node = derived[0] if derived else None
                if listed != derived_node:
                    entry.fail(f"table says {listed} but the adjacency gives {derived_node} "
                               f"({n_name} heading {h_name}, {c_name})")


def _sugg(key, valid) -> str:
    from .config import suggest

    return suggest(key, valid)
