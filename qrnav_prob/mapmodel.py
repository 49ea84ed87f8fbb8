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

import copy
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from . import kernels
from .angles import wrap
from .freespace import FreeSpace
from .headings import MOVE_COMMANDS, Command, Heading
from .mapindex import MapIndex

SIGN_FACING_CHECK_M = 0.3  # a sign must have this much free space in front of it
LABEL_CHUNK_CELLS = 20_000  # free cells labelled per block: bounds the (cells x nodes, cells x edges) tables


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
    index: MapIndex = field(init=False, repr=False)  # derived rasters, built on first use
    _labels_flat: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.node_names = list(self.nodes)
        self._labels_flat = self._build_labels().ravel()
        self.index = MapIndex(self)

    def with_signs(self, signs) -> MapModel:
        """The same map with its signs at other poses (the simulated world's, where the printed signs truly
        are). It shares the rasters, which do not depend on the signs; the tables derived from the signs are
        built again on first use."""
        twin = copy.copy(self)
        twin.signs = tuple(signs)
        twin.index = MapIndex(twin)
        return twin

    # -- frame -----------------------------------------------------------------------
    def heading_yaw(self, heading: Heading) -> float:
        """Map-frame yaw of a cardinal heading (clockwise = decreasing yaw)."""
        return wrap(self.north_yaw - int(heading) * math.pi / 2)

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
        x, y, yaw = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(yaw, float))
        f = self.free
        out = kernels.state_index(x.ravel(), y.ravel(), yaw.ravel(), self.north_yaw, self._labels_flat, f.x_min,
                                  f.y_min, 1.0 / f.resolution, f.width, f.height)
        return out.reshape(x.shape)

    def state_masses(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, w: np.ndarray) -> tuple[np.ndarray,
                                                                                                 np.ndarray]:
        """``state_index`` of (N,) float poses, and per state the weights of its poses summed."""
        f = self.free
        return kernels.state_masses(x, y, yaw, w, self.north_yaw, self._labels_flat, f.x_min, f.y_min,
                                    1.0 / f.resolution, f.width, f.height, self.n_states)

    def state_name(self, index: int) -> tuple[str, Heading]:
        return self.node_names[index // 4], Heading(index % 4)

    def state_number(self, node: str, heading: Heading) -> int:
        """The index of (node, heading) in a belief's distribution (inverse of ``state_name``)."""
        return self.node_names.index(node) * 4 + int(heading)

    def _build_labels(self) -> np.ndarray:
        """(4, H, W) node index of a pose in each cell with each heading (-1: not free)."""
        free = self.free
        iy, ix = np.nonzero(free.raster)
        labels = np.full((4, free.height, free.width), -1, np.int16 if len(self.nodes) < 2**13 else np.int32)
        for start in range(0, len(iy), LABEL_CHUNK_CELLS):
            part = slice(start, start + LABEL_CHUNK_CELLS)
            labels[:, iy[part], ix[part]] = self._label_cells(*free.cell_centres(ix[part], iy[part]))
        return labels

    def _label_cells(self, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        """(4, n) node index of poses at cell centres (cx, cy) with each heading."""
        centres = np.array([self.nodes[n].centre for n in self.node_names])
        d_node = np.hypot(cx[:, None] - centres[None, :, 0], cy[:, None] - centres[None, :, 1])
        nearest_node = d_node.argmin(1)
        in_zone = d_node.min(1) <= self.node_radius_m
        # edges once each, as (u, v, heading u->v)
        edges = [(u, v, h) for (u, h), v in self.adjacency.items() if h in (Heading.NORTH, Heading.EAST)]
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
        return np.where(in_zone[None, :], nearest_node[None, :], per_heading)
