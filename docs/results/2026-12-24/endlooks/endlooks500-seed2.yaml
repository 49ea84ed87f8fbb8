# The seed-2 headline trials at a5747b4: drives may end in a look 90 deg to either side (end_looks_deg, default).
trials: 500
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem}
  - {map: grid3}
