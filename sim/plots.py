"""Experiment pictures (Agg): trajectories with particles, and time-to-relocalise distributions."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from qrnav_prob.plots import draw_map_axes  # noqa: E402


def plot_trajectory(model, trajectory, particles_at: dict, path: Path, title: str) -> None:
    fig, ax = plt.subplots(figsize=(14, 4.5) if model.name == "DIEM" else (7, 7))
    draw_map_axes(ax, model, signs=True)
    if trajectory:
        tr = np.array([row[:7] for row in trajectory], float)
        phase = [row[7] for row in trajectory]
        for label, colour in (("before", "#1f77b4"), ("after", "#2ca02c")):
            sel = np.array([p == label for p in phase])
            if sel.any():
                ax.plot(tr[sel, 1], tr[sel, 2], ".", ms=2, color=colour, label=f"true ({label} kidnap)")
                ax.plot(tr[sel, 4], tr[sel, 5], ".", ms=1, color="#d62728", alpha=0.5)
        ax.plot([], [], ".", color="#d62728", label="estimated")
    for key, colour in (("kidnap", "#9467bd"), ("relocalised", "#8c564b")):
        p = particles_at.get(key)
        if p is not None:
            ax.plot(p[:, 0], p[:, 1], ",", color=colour, alpha=0.6)
            ax.plot([], [], "s", color=colour, ms=3, label=f"particles at {key}")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_experiment(rows, first, model, out: Path) -> list[Path]:
    pics = []
    if first is not None:
        d, (trajectory, particles) = first
        p = out / "trajectory_trial0.png"
        plot_trajectory(model, trajectory, particles, p, f"{model.name} trial 0: {d['outcome']}")
        pics.append(p)
    fig, ax = plt.subplots(figsize=(7, 4))
    for nav, colour in (("ours", "#2ca02c"), ("baseline", "#d62728")):
        vals = [r["relocalise_s"] for r in rows if r["navigator"] == nav and r["relocalise_s"] is not None]
        n = sum(r["navigator"] == nav for r in rows)
        if n:
            ax.hist(vals, bins=30, alpha=0.6, color=colour,
                    label=f"{'qrnav_prob' if nav == 'ours' else 'original'}: relocalised {len(vals)}/{n}")
    ax.set_xlabel("time from put-down to relocalised [s]")
    ax.set_ylabel("trials")
    ax.legend()
    ax.set_title(f"{model.name}: time to relocalise")
    fig.tight_layout()
    p = out / "relocalise_time.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    pics.append(p)
    return pics
