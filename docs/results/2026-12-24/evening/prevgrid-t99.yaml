trials: 500
seed: 2
base: {map: grid3, policy: active, no_baseline: true, camera_profile: tb4-preview}
cells:
  - {robot.navigator.confidence_threshold: 0.99}
