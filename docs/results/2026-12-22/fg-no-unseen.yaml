trials: 100
seed: 5
base: {map: diem, estimator: fg, no_baseline: true, odometry_drift: 0.05}
cells:
  - {robot.estimator.common.unseen.enabled: false}
