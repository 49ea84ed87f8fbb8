# The first 100 headline trials per map in the world with misplaced signs (3e9b45d), the filter as at 96dc2b0 (before the allowance).
trials: 100
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem}
  - {map: grid3}
