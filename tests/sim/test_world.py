"""The simulated world's signs: where the printed signs truly are, off the poses the map (and so the robot) has."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from qrnav_prob.angles import wrap
from qrnav_prob.profiles.camera import load_camera_profile
from sim.camera import AnalyticCamera
from sim.mission import _Trial
from sim.scenario import load_scenario, plan_trial
from sim.world import WorldConfig, placed_signs


def _offsets(model, placed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each placed sign's offset from its mapped pose: along its wall, out of it, and its face's turn."""
    along, across, turn = [], [], []
    for s, p in zip(model.signs, placed.signs, strict=True):
        nx, ny = math.cos(s.yaw), math.sin(s.yaw)
        dx, dy = p.x - s.x, p.y - s.y
        along.append(-dx * ny + dy * nx)
        across.append(dx * nx + dy * ny)
        turn.append(wrap(p.yaw - s.yaw))
    return np.array(along), np.array(across), np.array(turn)


def test_each_sign_is_off_its_mapped_pose_by_the_worlds_placement_errors(diem):
    mapped = list(diem.signs)
    cfg = WorldConfig(sign_along_sigma_m=0.05, sign_across_sigma_m=0.02, sign_yaw_sigma_deg=2.0)
    draws = [_offsets(diem, placed_signs(diem, cfg, np.random.default_rng([7, k]))) for k in range(40)]
    along, across, turn = (np.concatenate([d[i] for d in draws]) for i in range(3))
    assert len(along) == 40 * len(mapped)
    assert abs(along.std() / 0.05 - 1) < 0.1 and abs(across.std() / 0.02 - 1) < 0.1
    assert abs(turn.std() / math.radians(2.0) - 1) < 0.1
    assert abs(along.mean()) < 0.01 and abs(np.corrcoef(along, across)[0, 1]) < 0.1
    assert list(diem.signs) == mapped  # the map the robot has is untouched
    placed = placed_signs(diem, cfg, np.random.default_rng(1))
    assert [(s.key, s.payload, s.node, s.side) for s in placed.signs] == [(s.key, s.payload, s.node, s.side)
                                                                          for s in mapped]
    assert placed.free is diem.free and placed.index is not diem.index


def test_a_world_without_placement_errors_has_the_maps_signs(diem):
    exact = WorldConfig(sign_along_sigma_m=0.0, sign_across_sigma_m=0.0, sign_yaw_sigma_deg=0.0)
    assert placed_signs(diem, exact, np.random.default_rng(1)) is diem


def test_the_camera_reads_a_sign_where_the_world_placed_it_not_where_the_map_says(grid3):
    """A sign 0.3 m along its wall from its mapped place is read 1.5 m away at the bearing of where it is."""
    k = 0
    sign = grid3.signs[k]
    nx, ny = math.cos(sign.yaw), math.sin(sign.yaw)
    moved = grid3.with_signs([s if i != k else dataclasses.replace(s, x=s.x - 0.3 * ny, y=s.y + 0.3 * nx)
                              for i, s in enumerate(grid3.signs)])
    pose = np.array([sign.x + 1.5 * nx, sign.y + 1.5 * ny, wrap(sign.yaw + math.pi)])
    camera = AnalyticCamera(moved, load_camera_profile("tb4-720p"), certain=True)
    readings = [r for r in camera.read(pose, 0.0, (), np.random.default_rng(3), 0.0) if r.sign == k]
    assert readings
    s = moved.signs[k]
    where_it_is = wrap(math.atan2(s.y - pose[1], s.x - pose[0]) - pose[2])
    assert abs(wrap(readings[0].sighting.bearing_rad - where_it_is)) < math.radians(2.0)
    assert abs(wrap(readings[0].sighting.bearing_rad)) > math.radians(8.0)  # the map's sign is dead ahead


def test_a_trials_camera_sees_the_signs_as_the_world_placed_them(diem):
    scenario = load_scenario("kidnap")
    plan = plan_trial(diem, scenario, 2, 0)
    trial = _Trial(diem, scenario, plan, "ours", False, None, False, 0.1)
    expected = placed_signs(diem, scenario.world, np.random.default_rng([plan.seed, 5]))
    assert np.allclose(trial.camera.view.xy, [[s.x, s.y] for s in expected.signs])
    assert not np.allclose(trial.camera.view.xy, [[s.x, s.y] for s in diem.signs])
    assert trial.stack.estimator.map is diem  # the robot keeps the map's poses
