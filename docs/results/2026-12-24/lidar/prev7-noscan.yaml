trials: 100
seed: 7
base: {map: diem, policy: active, no_baseline: true, camera_profile: tb4-preview}
cells:
  - {robot.estimator.common.scan.enabled: false}
