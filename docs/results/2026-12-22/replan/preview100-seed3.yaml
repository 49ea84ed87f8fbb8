trials: 100
seed: 3
base: {map: diem, camera_profile: tb4-preview, policy: active, no_baseline: true}
cells:
  - {}
