"""`qrnav demo`: one mission on the DIEM map with a kidnap mid-leg, told as it happens."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from qrnav_prob.estimation import DEFAULT_ESTIMATOR
from qrnav_prob.headings import Heading
from qrnav_prob.mapfile import load_map

from .mission import KidnapPlan, run_trial
from .world import WorldConfig


def run(args) -> int:
    model = load_map(args.map)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = ("A", Heading.WEST) if "A" in model.nodes else model.arrival_states()[0]
    put_down = (16.0, -6.0, 1.2) if model.name == "DIEM" else tuple(model.nodes[model.node_names[-1]].centre) + (0.5,)
    kidnap = KidnapPlan(args.kidnap_at, 5.0, put_down, announced=True)
    print(f"qrnav demo: map {model.name}, seed {args.seed}, start {start[0]}/{start[1].name}, kidnap at "
          f"{args.kidnap_at:.0f} s, put down at {put_down}")
    res = run_trial(model, args.seed, start, kidnap, "ours", DEFAULT_ESTIMATOR, WorldConfig(camera=args.camera),
                    record=True, verbose=print)
    base = run_trial(model, args.seed, start, kidnap, "baseline", "deadreckoning", WorldConfig(camera=args.camera))
    print("\nsummary")
    for r in (res, base):
        reloc = None if r.relocalise_s is None else round(r.relocalise_s, 1)
        print(f"  {'qrnav_prob' if r.navigator == 'ours' else 'original  '}: {r.outcome:<22} end {r.end_node} "
              f"(signs lead to {r.oracle_node}), relocalised after {reloc} s, transitions {r.transitions} "
              f"({r.wrong_transitions} wrong), collisions {r.collisions}, {r.sim_time_s:.0f} s simulated in "
              f"{r.cpu_s:.1f} s CPU")
    from .plots import plot_trajectory  # matplotlib: a slow import only the pictures need

    png = out / "demo.png"
    plot_trajectory(model, res.trajectory, res.particles_at, png, f"qrnav demo: {res.outcome}")
    (out / "demo.json").write_text(json.dumps({"ours": res.row(), "baseline": base.row()}, indent=1))
    print(f"  wrote {png} and {out / 'demo.json'}")
    if args.gif:
        gif = out / "demo.gif"
        _animate(model, res.trajectory, gif)
        print(f"  wrote {gif}")
    return 0


def _animate(model, trajectory, path: Path) -> None:
    import matplotlib  # matplotlib: a slow import only the animation needs

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib
    from matplotlib.animation import FuncAnimation, PillowWriter  # matplotlib

    from qrnav_prob.plots import draw_map_axes  # matplotlib

    tr = np.array([row[:7] for row in trajectory], float)
    fig, ax = plt.subplots(figsize=(12, 3.6))
    draw_map_axes(ax, model)
    (true_line,) = ax.plot([], [], "-", color="#1f77b4", lw=1.5, label="true")
    (est_line,) = ax.plot([], [], "-", color="#d62728", lw=1, label="estimated")
    ax.legend(loc="upper right", fontsize=7)
    step = max(1, len(tr) // 150)

    def frame(i):
        k = i * step
        true_line.set_data(tr[:k, 1], tr[:k, 2])
        est_line.set_data(tr[:k, 4], tr[:k, 5])
        ax.set_title(f"t = {tr[min(k, len(tr) - 1), 0]:.0f} s")
        return true_line, est_line

    FuncAnimation(fig, frame, frames=len(tr) // step + 1, blit=False).save(path, writer=PillowWriter(fps=12))
    plt.close(fig)
