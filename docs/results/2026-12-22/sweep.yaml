trials: 100
seed: 5
grid:
  map: [diem, grid3, tee]
  odometry_drift: [0.02, 0.05, 0.10]
  estimator: [pf, fg]
