"""Pictures (matplotlib, Agg backend): kept out of the algorithms."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from .mapmodel import MapModel  # noqa: E402


def draw_map_axes(ax, m: MapModel, signs: bool = True) -> None:
    for c in m.free.corridors:
        ax.add_patch(Polygon(c.polygon, closed=True, facecolor="#f2f2f2", edgecolor="#999999", lw=0.6))
    for n in m.nodes.values():
        ax.plot(*n.centre, "o", color="#1f4e9c", ms=4)
        ax.annotate(n.name, n.centre, xytext=(4, 4), textcoords="offset points", color="#1f4e9c",
                    fontsize=9, weight="bold")
        for side, (x, y) in n.approach.items():
            ax.plot(x, y, "s", color="#2ca02c", ms=3)
            ax.annotate(side, (x, y), xytext=(2, -8), textcoords="offset points", fontsize=5, color="#2ca02c")
    if signs:
        for s in m.signs:
            colour = "#d62728" if s.command.value == "STOP" else "#ff7f0e"
            ax.arrow(s.x, s.y, 0.6 * math.cos(s.yaw), 0.6 * math.sin(s.yaw), width=0.05, color=colour,
                     length_includes_head=True)
            ax.annotate(s.payload, (s.x, s.y), fontsize=4.5, color=colour)
    pts = np.concatenate([c.polygon for c in m.free.corridors])
    ax.set_xlim(pts[:, 0].min() - 1, pts[:, 0].max() + 1)
    ax.set_ylim(pts[:, 1].min() - 1, pts[:, 1].max() + 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_map(m: MapModel, out: str) -> None:
    pts = np.concatenate([c.polygon for c in m.free.corridors])
    span = pts.max(0) - pts.min(0)
    fig, ax = plt.subplots(figsize=(min(16, 2 + span[0] / 5), min(10, 2 + span[1] / 5)))
    draw_map_axes(ax, m)
    ax.set_title(f"{m.name}: corridors, approach points, signs (arrow = facing)")
    fig.tight_layout()
    fig.savefig(out, dpi=150)
    plt.close(fig)
