trials: 150
seed: 4
base: {map: diem, camera_profile: tb4-preview, no_baseline: true}
cells:
  - {robot.estimator.common.motion.scale_walk: 0.0}
