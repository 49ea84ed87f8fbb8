# TRIAL (uncommitted): after a put-down every particle takes the cloud's mean wheel scale, never walked after.
trials: 100
seed: 3
base: {map: diem, camera_profile: tb4-preview, no_baseline: true, robot.estimator.common.motion.scale_walk: 0.0}
cells:
  - {}
