"""Scripted sequences shared by the estimator tests."""

from __future__ import annotations

import numpy as np

from qrnav_prob.estimation import Sighting
from qrnav_prob.headings import Heading
from sim.scripted import ScriptedRobot


def total_variation(a, b) -> float:
    return 0.5 * float(np.abs(a.belief().distribution - b.belief().distribution).sum())


def true_state(model, pose):
    return model.state_name(int(model.state_index(*np.asarray(pose)[:, None])[0]))


def robot_at_approach(model, sensor, node, heading: Heading, seed: int) -> ScriptedRobot:
    x, y = model.approach_point(node, heading)
    return ScriptedRobot((x, y, model.heading_yaw(heading)), sensor, np.random.default_rng(seed))


def run(estimators, events, on_sighting=None) -> int:
    n = 0
    for ev in events:
        for est in estimators:
            est.update(ev) if isinstance(ev, Sighting) else est.predict(ev)
        if isinstance(ev, Sighting):
            n += 1
            if on_sighting:
                on_sighting()
    return n
