trials: 60
seed: 11
grid:
  map: [diem]
  policy: [active]
  no_baseline: [true]
  robot.estimator.common.unseen.detect_probability: [0.8, 0.9, 0.95]
