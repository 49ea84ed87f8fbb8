"""The simulated lidar sees the building, not the map: its own walls, range noise and beams without a return."""

from __future__ import annotations

import math

import numpy as np

from sim.lidar import noisy_ranges, surveyed_walls
from sim.world import SimWorld, WorldConfig


def test_the_walls_are_off_the_maps_by_their_sigma_and_differ_per_draw(diem):
    rng = np.random.default_rng(0)
    walls = surveyed_walls(diem.free, 0.03, rng)
    moved = np.concatenate([w.polygon - m.polygon for w, m in zip(walls.corridors, diem.free.corridors, strict=True)])
    assert 0.02 < moved.std() < 0.04 and walls.resolution == diem.free.resolution / 2
    other = surveyed_walls(diem.free, 0.03, rng)
    assert not np.array_equal(other.corridors[0].polygon, walls.corridors[0].polygon)
    same = surveyed_walls(diem.free, 0.0, rng)
    assert all(np.array_equal(a.polygon, b.polygon) for a, b in zip(same.corridors, diem.free.corridors, strict=True))


def test_ranges_carry_noise_growing_with_range_and_a_share_of_beams_without_a_reading():
    rng = np.random.default_rng(1)
    truth = np.concatenate([np.full(20000, 1.0), np.full(20000, 8.0), np.full(1000, np.inf)])
    r = noisy_ranges(truth, 12.0, 0.01, 0.01, 0.05, rng)
    read = ~np.isnan(r)
    assert 0.04 < 1 - read.mean() < 0.06
    near, far = r[:20000][read[:20000]], r[20000:40000][read[20000:40000]]
    assert math.isclose(near.std(), 0.02, rel_tol=0.05) and math.isclose(far.std(), 0.09, rel_tol=0.05)
    assert abs(near.mean() - 1.0) < 0.001 and np.all(np.isinf(r[40000:][read[40000:]]))


def test_the_noise_kernel_gives_the_numpy_expressions_floats():
    """sim.kernels.lidar_noise: the numpy code it replaced, on the same draws from the same seed."""
    truth = np.random.default_rng(5).uniform(0.0, 14.0, 2000)
    truth[::7] = np.inf
    truth[3::11] = 0.001  # (clipped at 0 about half the time)
    got = noisy_ranges(truth, 12.0, 0.01, 0.02, 0.1, np.random.default_rng(6))
    rng = np.random.default_rng(6)
    returned = truth < 12.0
    noise = rng.standard_normal(len(truth)) * (0.01 + 0.02 * np.where(returned, truth, 0.0))
    want = np.where(returned, np.clip(truth + noise, 0.0, 12.0), np.inf)
    want[rng.random(len(truth)) < 0.1] = np.nan
    assert np.array_equal(got, want, equal_nan=True) and np.isnan(want).sum() > 100 and (want == 0.0).sum() > 0


def test_a_world_scan_is_the_buildings_walls_not_the_maps(diem):
    cfg = WorldConfig(static_obstacles=0, moving_obstacles=0)
    start = (*diem.approach_point("C", diem.arrival_states()[0][1]), 0.0)
    world = SimWorld(diem, cfg, np.random.default_rng(2), start)
    scan = world.scan()
    mapped = diem.free.clearances(start[0], start[1], start[2] + np.linspace(-np.pi, np.pi, cfg.scan_beams,
                                                                                  endpoint=False), cfg.lidar_range_m)
    both = np.isfinite(scan.ranges) & (scan.ranges < cfg.lidar_range_m) & (mapped < cfg.lidar_range_m)
    error = scan.ranges[both] - mapped[both]
    assert both.sum() > 100 and 0.005 < np.median(np.abs(error)) < 0.1
    assert np.isnan(scan.ranges).sum() > 0  # dropouts
    exact = SimWorld(diem, WorldConfig(static_obstacles=0, moving_obstacles=0, wall_sigma_m=0.0, lidar_sigma_m=0.0,
                                       lidar_sigma_share=0.0, lidar_dropout=0.0), np.random.default_rng(2), start)
    perfect = exact.scan().ranges
    ok = perfect < cfg.lidar_range_m
    off = np.abs(perfect[ok] - mapped[ok])  # the map's walls at half its cell: the same but at grazing rays
    assert np.median(off) < np.median(np.abs(error))


def numpy_obstacle_clearances(world, d, rel_angles, max_m):
    """The numpy code ``kernels.obstacle_clearances`` replaced: (ray, disc) arrays of the discs near the robot."""
    x, y = float(world.pose[0]), float(world.pose[1])
    a = world.pose[2] + np.asarray(rel_angles, float)
    near = [o for o in world.obstacles if abs(o.x - x) < max_m + o.r and abs(o.y - y) < max_m + o.r]
    if not near:
        return d
    obs = np.array([(o.x - x, o.y - y, o.r**2) for o in near])
    dx, dy = np.cos(a)[:, None], np.sin(a)[:, None]
    along = obs[None, :, 0] * dx + obs[None, :, 1] * dy
    gap = obs[None, :, 2] - ((obs[:, 0] ** 2 + obs[:, 1] ** 2)[None, :] - along**2)
    hit = (along > 0) & (gap > 0)
    dist = np.where(hit, np.maximum(0.0, along - np.sqrt(np.maximum(gap, 0.0))), np.inf)
    return np.minimum(d, dist.min(1))


def test_the_rays_stop_at_the_obstacles_as_the_numpy_code_stopped_them(diem):
    cfg = WorldConfig(static_obstacles=4, moving_obstacles=2)
    rng = np.random.default_rng(7)
    start = (*diem.approach_point("C", diem.arrival_states()[0][1]), 0.0)
    world = SimWorld(diem, cfg, rng, start)
    angles = np.linspace(-np.pi, np.pi, 361, endpoint=False)
    blocked = 0
    for ox, oy in diem.free.sample(60, rng):  # the robot beside each obstacle in turn, and anywhere
        o = world.obstacles[int(rng.integers(len(world.obstacles)))]
        world.pose = np.array([o.x + rng.uniform(-1.5, 1.5), o.y + rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)])
        for pose in (world.pose.copy(), np.array([ox, oy, 0.3])):
            world.pose = pose
            for max_m in (3.0, 12.0):
                walls = world.walls.clearances(float(pose[0]), float(pose[1]), pose[2] + angles, max_m)
                got = world.clearances(angles, max_m)
                assert np.array_equal(got, numpy_obstacle_clearances(world, walls, angles, max_m))
                blocked += int((got < walls).sum())
    assert blocked > 1000  # the discs cut many rays


def test_the_same_building_is_rasterised_once_and_its_draws_still_taken(diem):
    """A trial's two runs (ours, the original's) draw the same walls from the same seed: the second gets the
    first's raster, read-only, and its generator moves on exactly as if it had built its own."""
    a_rng, b_rng = np.random.default_rng(11), np.random.default_rng(11)
    a = surveyed_walls(diem.free, 0.03, a_rng)
    b = surveyed_walls(diem.free, 0.03, b_rng)
    assert b is a and not a.raster.flags.writeable
    assert a_rng.bit_generator.state == b_rng.bit_generator.state
    other = surveyed_walls(diem.free, 0.03, np.random.default_rng(12))
    assert other is not a and not np.array_equal(other.raster, a.raster)
