# The 720p headline runs (diem500, grid500: the same trials, seed 2) with a scan fused every 0.5 m instead of
# 0.25 m: does the preview's gain from fusing scans less often cost anything where the camera is good?
trials: 500
seed: 2
base: {policy: active, no_baseline: true, camera_profile: tb4-720p, robot.estimator.common.scan.min_d: 0.5}
grid:
  map: [diem, grid3]
