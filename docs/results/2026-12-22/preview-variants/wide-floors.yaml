trials: 100
seed: 3
base: {map: diem, camera_profile: tb4-preview, no_baseline: true}
cells:
  - {robot.estimator.common.sighting.bearing_sigma_floor_deg: 4.0, robot.estimator.common.sighting.range_sigma_floor_m: 0.15}
