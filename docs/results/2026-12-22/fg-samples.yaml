trials: 100
seed: 5
base: {map: diem, estimator: fg, no_baseline: true}
grid:
  odometry_drift: [0.05, 0.10]
  robot.estimator.fg.samples: [256, 512]
