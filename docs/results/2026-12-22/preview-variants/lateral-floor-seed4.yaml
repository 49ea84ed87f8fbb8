# Run with an uncommitted trial parameter (SightingModelConfig.lateral_sigma_floor_m: bearing variance += (floor / range)^2),
# not kept; the default cells are runnable as they are.
trials: 150
seed: 4
base: {map: diem, no_baseline: true}
cells:
  - {camera_profile: tb4-preview}
  - {camera_profile: tb4-preview, robot.estimator.common.sighting.lateral_sigma_floor_m: 0.1}
  - {camera_profile: tb4-720p}
  - {camera_profile: tb4-720p, robot.estimator.common.sighting.lateral_sigma_floor_m: 0.1}
