trials: 100
seed: 4
base: {map: diem, policy: active, no_baseline: true, odometry_drift: 0.10}
cells:
  - {robot.estimator.common.motion.scale_walk: 0.01}
  - {robot.estimator.common.motion.scale_walk: 0.02}
