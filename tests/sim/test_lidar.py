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
