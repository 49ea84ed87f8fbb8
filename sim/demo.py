"""`qrnav demo`: one kidnapped mission (DIEM by default), told as it happens, ours beside the original."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from qrnav_prob.mapfile import load_map

from .mission import run_trial
from .scenario import Scenario, load_scenario, plan_trial, scenario_names


def demo_scenario(args) -> Scenario:
    """The scenario named, else the map's shipped demo, else the kidnap scenario on that map."""
    if args.scenario:
        scenario = load_scenario(args.scenario)
    else:
        model = load_map(args.map)
        name = f"demo-{model.name.lower()}"
        scenario = load_scenario(name) if name in scenario_names() else \
            dataclasses.replace(load_scenario("kidnap"), map=args.map, name=f"kidnap on {model.name}")
        if scenario.map != args.map and name not in scenario_names():
            scenario = dataclasses.replace(scenario, map=args.map)
    if args.camera:
        scenario = dataclasses.replace(scenario, world=dataclasses.replace(scenario.world, camera=args.camera))
    return scenario


def run(args) -> int:
    scenario = demo_scenario(args)
    model = load_map(scenario.map)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plan = plan_trial(model, scenario, args.seed, 0)
    first = plan.kidnaps[0] if plan.kidnaps else None
    when = f"at {plan.at_s:.0f} s" if plan.at_s >= 0 else f"after {100 * first.share:.0f}% of the route" if first \
        else "never"
    print(f"qrnav demo: scenario {scenario.name}, map {model.name}, seed {args.seed}, start "
          f"{plan.start[0]}/{plan.start[1].name}, lifted {when}, put down at "
          f"{np.round(first.pose, 2).tolist() if first else '-'}; camera {scenario.world.camera} "
          f"{scenario.world.camera_profile}, odometry {scenario.world.odometry}")
    res = run_trial(model, scenario, plan, "ours", record=True, verbose=print)
    base = run_trial(model, scenario, plan, "baseline")
    print("\nsummary")
    for r in (res, base):
        row = r.row()
        print(f"  {'qrnav_prob' if r.navigator == 'ours' else 'original  '}: {r.outcome:<22} end {r.end_node} "
              f"(signs lead to {r.oracle_node}), relocalised after {row['relocalise_s']} s, transitions "
              f"{row['transitions']} ({row['wrong_transitions']} wrong), collisions {r.collisions}, "
              f"{r.sim_time_s:.0f} s simulated in {r.cpu_s:.1f} s CPU")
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
