"""`qrnav map ...`: check, show, next, layout."""

from __future__ import annotations

import math

import yaml

from .config import picture_path
from .errors import QrnavError
from .headings import Command, Heading
from .layout import place_signs, route_commands
from .mapfile import SIGN_SIZE_RANGE_M, load_map


def check(args) -> int:
    m = load_map(args.map)
    print(f"{m.source}: ok: map '{m.name}', {len(m.nodes)} nodes, "
          f"{len(m.adjacency) // 2} edges, {len(m.signs)} signs, {m.free.area_m2:.0f} m2 free")
    return 0


def show(args) -> int:
    m = load_map(args.map)
    print(f"map {m.name} ({m.source}); frame '{m.frame_id}', NORTH yaw {m.heading_yaw(Heading.NORTH):+.3f} rad")
    print("\nnode  centre              approach points")
    for n in m.nodes.values():
        pts = "  ".join(f"{side}({x:.2f},{y:.2f})" for side, (x, y) in n.approach.items())
        print(f"{n.name:<5} ({n.centre[0]:7.2f},{n.centre[1]:7.2f})  {pts}")
    print("\nedges")
    for (u, h), v in sorted(m.adjacency.items(), key=lambda kv: (kv[0][0], int(kv[0][1]))):
        print(f"  {u} --{h.name}--> {v}")
    print("\nsign      payload       pose (x, y, yaw deg)        size")
    for s in m.signs:
        print(f"{s.key:<9} {s.payload:<13} ({s.x:7.2f},{s.y:7.2f},{math.degrees(s.yaw):7.1f})  {s.size_m:.2f} m")
    if args.png:
        out = picture_path("--png", args.png)
        from .plots import draw_map  # matplotlib: a slow import only pictures need

        draw_map(m, out)
        print(f"\nwrote {out}")
    return 0


def next_entry(args) -> int:
    m = load_map(args.map)
    if args.node not in m.nodes:
        raise QrnavError("node", f"unknown node '{args.node}' (map has {' '.join(m.nodes)})")
    try:
        heading = Heading[args.heading.upper()]
    except KeyError:
        raise QrnavError("heading", f"unknown heading '{args.heading}' (NORTH, EAST, SOUTH, WEST)") from None
    try:
        command = Command(args.cmd.upper())
    except ValueError:
        raise QrnavError("command", f"unknown command '{args.cmd}' "
                         f"({', '.join(c.value for c in Command)})") from None
    nxt = m.next_state(args.node, heading, command)
    print("none" if nxt is None else f"{nxt[0]} {nxt[1].name}")
    return 0


def layout(args) -> int:
    m = load_map(args.map, signs_required=False)  # a new map's draft has no signs yet
    if args.stop not in m.nodes:
        raise QrnavError("--stop", f"unknown node '{args.stop}'")
    lo, hi = SIGN_SIZE_RANGE_M
    if not lo <= args.size <= hi:  # (NaN fails this too) the same bounds as a map file's size_m
        raise QrnavError("--size", f"a printed code is {lo} to {hi} m, got {args.size}")
    signs = place_signs(m, route_commands(m, args.stop), size_m=args.size, with_ids=args.ids)
    print(yaml.safe_dump({"stop_node": args.stop, "signs": signs}, default_flow_style=None, sort_keys=False),
          end="")
    return 0
