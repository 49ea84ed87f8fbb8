"""Sweep files: the cells they name, and one-line refusals of what they get wrong."""

from __future__ import annotations

import pytest

from qrnav_prob.errors import QrnavError
from sim.sweep import cell_name, load_sweep


def write(tmp_path, text):
    p = tmp_path / "sweep.yaml"
    p.write_text(text)
    return str(p)


def test_a_grid_is_the_product_of_its_axes_over_the_base(tmp_path):
    s = load_sweep(write(tmp_path, "trials: 7\nseed: 4\nbase: {camera_profile: vga, no_baseline: true}\ngrid:\n"
                                   "  map: [diem, grid3]\n  odometry_drift: [0.02, 0.10]\n  estimator: [pf, fg]\n"
                                   "cells:\n  - {map: diem, policy: passive, threshold: 0.99, particles: 500}\n"))
    assert (s.trials, s.seed, len(s.cells)) == (7, 4, 9)
    grid_cell = s.cells[cell_name({"map": "grid3", "odometry_drift": 0.1, "estimator": "fg"})]
    assert grid_cell.scenario.map == "grid3" and grid_cell.estimators == ("fg",)
    assert grid_cell.scenario.world.odometry == "0.1" and grid_cell.scenario.robot.odometry_profile == "drift-10pct"
    assert grid_cell.scenario.world.camera_profile == "vga"
    assert grid_cell.baseline is False
    listed = s.cells[cell_name({"map": "diem", "policy": "passive", "threshold": 0.99, "particles": 500})]
    assert listed.policies == ("passive",)
    assert listed.scenario.robot.navigator.confidence_threshold == 0.99
    assert listed.scenario.robot.estimator.pf.n_particles == 500


def test_robot_dotted_paths_override_the_robot_config(tmp_path):
    s = load_sweep(write(tmp_path, "grid:\n  robot.estimator.common.unseen.detect_probability: [0.5, 0.9]\n"))
    assert sorted(c.scenario.robot.estimator.common.unseen.detect_probability for c in s.cells.values()) == [0.5, 0.9]


def test_world_names_override_the_simulated_world(tmp_path):
    s = load_sweep(write(tmp_path, "grid:\n  world.sign_along_sigma_m: [0.0, 0.1]\n"))
    assert sorted(c.scenario.world.sign_along_sigma_m for c in s.cells.values()) == [0.0, 0.1]
    assert len({c.scenario.robot for c in s.cells.values()}) == 1  # the world's, not the robot's


@pytest.mark.parametrize("text, match", [
    ("grid:\n  mapp: [diem]\n", "unknown axis 'mapp'.*map"),
    ("grid:\n  map: []\n", "at least one value"),
    ("grid:\n  map: [nowhere]\n", "nowhere"),
    ("grid:\n  odometry_drift: [0.9]\n", "odometry-drift"),
    ("grid:\n  estimator: [kalman]\n", "unknown estimator 'kalman'"),
    ("trials: 0\ngrid:\n  map: [diem]\n", "trials"),
    ("seed: 1\n", "needs 'grid' or 'cells'"),
    ("grid:\n  robot.estimator.pf.n_particles: [-3]\n", "n_particles"),
    ("grid:\n  world.sign_along: [0.1]\n", "sign_along"),
    ("grid:\n  world.sign_yaw_sigma_deg: [-1]\n", "sign_yaw_sigma_deg"),
    ("cells:\n  - {map: diem}\n  - {map: diem}\n", "appears twice"),
    ("grid: [1, 2\n", "sweep.yaml"),
])
def test_a_bad_sweep_file_is_one_line_naming_where(tmp_path, text, match):
    with pytest.raises(QrnavError, match=match) as info:
        load_sweep(write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_cell_names_are_file_safe():
    assert cell_name({"map": "maps/my map.yaml", "odometry_drift": 0.05}) == "map-maps+my+map.yaml_odometry_drift-0.05"
