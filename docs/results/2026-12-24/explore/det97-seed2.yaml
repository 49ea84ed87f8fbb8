# Exploration: negative information at detect_probability 0.97 (default 0.9) on the first 200 headline trials.
# Run at 6cd2c40 with the motion kernels of 1bfc03a being written meanwhile (they give the same rows).
trials: 200
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem, robot.estimator.common.unseen.detect_probability: 0.97}
  - {map: grid3, robot.estimator.common.unseen.detect_probability: 0.97}
