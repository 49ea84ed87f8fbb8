trials: 100
seed: 4
base: {map: diem, policy: active, no_baseline: true, odometry_drift: 0.10}
cells:
  - {robot.estimator.pf.put_down.scale_prior_share: 0.25}
  - {robot.estimator.pf.put_down.scale_prior_share: 0.5}
