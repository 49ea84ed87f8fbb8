trials: 100
seed: 3
base: {map: diem, camera_profile: tb4-preview, no_baseline: true}
cells:
  - {robot.navigator.confidence_threshold: 0.99}
