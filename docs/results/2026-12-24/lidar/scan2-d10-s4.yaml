# Ran on c9021e1's tree while robot.estimator.common.scan.min_a defaulted to 0.25 (before it became 1.0):
# to rerun a cell with scans and no min_a of its own, add robot.estimator.common.scan.min_a: 0.25 to it.
trials: 100
seed: 4
base: {map: diem, policy: active, no_baseline: true, odometry_drift: 0.10}
cells:
  - {robot.estimator.common.scan.min_a: 1.0}
  - {world.wall_sigma_m: 0.08, world.static_obstacles: 8, world.moving_obstacles: 4}
  - {robot.estimator.common.scan.enabled: false, world.wall_sigma_m: 0.08, world.static_obstacles: 8, world.moving_obstacles: 4}
