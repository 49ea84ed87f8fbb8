"""Experiment pictures (Agg): trajectories with particles, and time-to-relocalise distributions."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from qrnav_prob.plots import draw_map_axes  # noqa: E402

from .scorer import BIN_EDGES, expected_calibration_error  # noqa: E402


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


def _cdf(ax, values, label, colour, total: int | None = None):
    """The share of ``total`` (default: the values) at or below each value: None values never arrive."""
    v = np.sort(np.asarray([x for x in values if x is not None], float))
    n = total or len(v)
    if len(v):
        ax.step(v, np.arange(1, len(v) + 1) / n, where="post", color=colour, label=f"{label} ({len(v)} of {n})")


def plot_experiment(rows, model, out: Path) -> list[Path]:
    """Per navigator (and estimator, and policy): CDFs of time to the first sign read, time to relocalise and
    distance driven after a put-down; the recorded trial's trajectory."""
    pics = []
    record = sorted((out / "parts").glob("*.record.json")) if (out / "parts").is_dir() else []
    if record:
        extra = json.loads(record[0].read_text())
        if extra and extra[0].get("_trajectory"):
            d = extra[0]
            particles = {k: np.array(v) for k, v in d.get("_particles", {}).items()}
            p = out / "trajectory_trial0.png"
            plot_trajectory(model, d["_trajectory"], particles, p, f"{model.name} trial {d['trial']}: {d['outcome']}")
            pics.append(p)
    groups: dict = {}
    for r in rows:
        if not r.get("kidnapped"):
            continue
        label = "original" if r["navigator"] == "baseline" else f"qrnav_prob {r['estimator']}" + \
            (f" {r['policy']}" if r.get("policy") else "") + (" (ids)" if r.get("cell") == "ids" else "")
        groups.setdefault(label, []).extend(r.get("put_downs", []))
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    colours = ["#2ca02c", "#1f77b4", "#9467bd", "#8c564b", "#d62728"]
    for (label, pds), colour in zip(sorted(groups.items()), colours * 4, strict=False):
        for ax, key in zip(axes, ("first_sighting_s", "relocalise_s", "relocalise_m"), strict=True):
            _cdf(ax, [pd.get(key) for pd in pds], label, colour, len(pds))
    for ax, title in zip(axes, ("time to the first sign read [s]", "time to relocalise [s]",
                                "distance driven to relocalise [m]"), strict=True):
        ax.set_xlabel(title)
        ax.set_ylabel("share of put-downs")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    if axes[1].get_legend_handles_labels()[0]:  # (no curve when no put-down was relocalised)
        axes[1].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{model.name}: after each put-down (kidnapped trials; unrelocalised put-downs never reach 1)")
    fig.tight_layout()
    p = out / "relocalise_cdf.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    pics.append(p)
    pics.append(plot_reliability(rows, model, out / "reliability.png"))
    return pics


def plot_reliability(rows, model, path: Path) -> Path:
    """Reliability diagrams over every tick (top (node, heading)) and every sighting (the sign acted on), per
    navigator / estimator / policy: observed accuracy against the stated probability, bin by bin."""
    groups: dict = {}
    for r in rows:
        if not r.get("kidnapped") or r["navigator"] == "baseline" or "calibration_state_bins" not in r:
            continue
        label = f"{r['estimator']} {r.get('policy', '')}" + (" (ids)" if r.get("cell") == "ids" else "")
        g = groups.setdefault(label.strip(), [np.zeros((len(BIN_EDGES) - 1, 3)), np.zeros((len(BIN_EDGES) - 1, 3))])
        g[0] += np.asarray(r["calibration_state_bins"], float)
        g[1] += np.asarray(r["calibration_sign_bins"], float)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    colours = ["#2ca02c", "#1f77b4", "#9467bd", "#8c564b", "#d62728"]
    panels = ((axes[0], 0, "top (node, heading), every tick"), (axes[1], 1, "sign acted on, every sighting"))
    for ax, k, title in panels:
        ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--")
        for (label, bins), colour in zip(sorted(groups.items()), colours * 4, strict=False):
            b = bins[k]
            ok = b[:, 0] > 0
            ece = expected_calibration_error(b)
            ax.plot(b[ok, 1] / b[ok, 0], b[ok, 2] / b[ok, 0], "o-", color=colour, ms=4,
                    label=f"{label} (ECE {ece:.3f}, n={int(b[:, 0].sum())})" if ece is not None else label)
        ax.set_xlabel("stated probability (bin mean)")
        ax.set_ylabel("share right")
        ax.set_title(title, fontsize=10)
        ax.set_xlim(0, 1.01)
        ax.set_ylim(0, 1.01)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{model.name}: calibration after put-downs (bins of 0.1; 0.9, 0.95, 0.97, 0.99, 1)")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_sweep(rows, axes: dict[str, dict], summary: dict, out: Path) -> list[Path]:
    """A sweep's pictures: kidnapped success (Wilson 95% CI) against each swept axis, one line per setting of
    the other axes; and the time-to-relocalise CDF of every cell."""
    pics = []
    names = sorted({k for combo in axes.values() for k in combo})
    for axis in names:
        values = list(dict.fromkeys(combo.get(axis) for combo in axes.values()))
        if len(values) < 2:
            continue
        lines: dict = {}
        for cell, combo in axes.items():
            rest = tuple((k, str(v)) for k, v in combo.items() if k != axis)
            lines.setdefault(rest, []).append((values.index(combo.get(axis)), summary[cell]))
        fig, ax = plt.subplots(figsize=(7, 4))
        for rest, points in lines.items():
            points = [(i, s) for i, s in sorted(points, key=lambda p: p[0]) if s["kidnapped_success_rate"] is not None]
            if not points:
                continue
            xs = [i for i, _ in points]
            rate = np.array([s["kidnapped_success_rate"] for _, s in points])
            lo = np.array([s["kidnapped_success_ci95"][0] for _, s in points])
            hi = np.array([s["kidnapped_success_ci95"][1] for _, s in points])
            ax.errorbar(xs, rate, yerr=[rate - lo, hi - rate], marker="o", capsize=3,
                        label=", ".join(f"{k}={v}" for k, v in rest) or "all")
        ax.set_xticks(range(len(values)), [str(v) for v in values])
        ax.set_xlabel(axis)
        ax.set_ylabel("kidnapped success (95% CI)")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
        fig.tight_layout()
        p = out / f"success_by_{axis}.png"
        fig.savefig(p, dpi=120)
        plt.close(fig)
        pics.append(p)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for cell in axes:
        pds = [pd for r in rows if r["cell"] == cell and r["navigator"] == "ours" and r.get("kidnapped")
               for pd in r.get("put_downs", [])]
        _cdf(ax, [pd.get("relocalise_s") for pd in pds], cell, None, len(pds))
    ax.set_xlabel("time to relocalise after a put-down [s]")
    ax.set_ylabel("share of put-downs")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    p = out / "relocalise_cdf_by_cell.png"
    fig.savefig(p, dpi=120)
    plt.close(fig)
    pics.append(p)
    return pics
