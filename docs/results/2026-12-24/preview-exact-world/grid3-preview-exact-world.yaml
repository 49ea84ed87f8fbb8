# GRID3 at the stock preview, the same 500 trials as prevgrid500 (seed 2, active), in a world whose signs sit
# exactly where the map says: do the wrong sure decisions (24 of 2561 there) come from the signs' placement error,
# which every reading of one sign shares and the estimators fuse as independent?
trials: 500
seed: 2
base: {map: grid3, policy: active, no_baseline: true, camera_profile: tb4-preview}
cells:
  - {world.sign_along_sigma_m: 0.0, world.sign_across_sigma_m: 0.0, world.sign_yaw_sigma_deg: 0.0}
