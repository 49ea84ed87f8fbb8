trials: 100
seed: 4
base: {map: diem, policy: active, no_baseline: true, odometry_drift: 0.10}
cells:
  - {world.wall_sigma_m: 0.08, world.static_obstacles: 8, world.moving_obstacles: 4}
