trials: 500
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem}
  - {map: grid3}
