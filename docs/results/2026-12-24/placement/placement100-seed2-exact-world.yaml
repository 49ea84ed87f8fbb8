# The first 100 of the same trials, active, in a world whose signs sit exactly where the map says (e8dcee5; run as placement200-seed2-exact-world.yaml):
# what the placement error costs.
trials: 100
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem, world.sign_along_sigma_m: 0.0, world.sign_across_sigma_m: 0.0, world.sign_yaw_sigma_deg: 0.0}
  - {map: grid3, world.sign_along_sigma_m: 0.0, world.sign_across_sigma_m: 0.0, world.sign_yaw_sigma_deg: 0.0}
