# Exploration of DIEM's under-confidence: the filter's odometry inflation 1.0 (default 1.5); misread floor 0.005 (default 0.02).
# Run at 6cd2c40 (the motion kernels of 1bfc03a give the same rows). The run read the profile from /tmp/exp/drift5-x1.yaml, this copy from its docs path (run from the repository root).
trials: 200
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem, filter_drift: docs/results/2026-12-24/explore/drift5-x1.yaml}
  - {map: diem, robot.estimator.common.sighting.misread_probability: 0.005}
