trials: 150
seed: 4
base: {map: diem, no_baseline: true, robot.estimator.common.sighting.bearing_sigma_floor_deg: 4.0, robot.estimator.common.sighting.range_sigma_floor_m: 0.15}
cells:
  - {camera_profile: tb4-preview}
  - {camera_profile: tb4-720p}
