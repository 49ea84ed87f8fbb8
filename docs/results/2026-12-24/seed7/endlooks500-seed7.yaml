# The end-look policy (a5747b4's; code 8da3d18) on 500 trials per map of seed 7, which no headline uses: does the
# DIEM median hold under 45 s on other trials?
trials: 500
seed: 7
base: {policy: active, no_baseline: true}
cells:
  - {map: diem}
  - {map: grid3}
