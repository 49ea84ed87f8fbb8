# Run at 88f4343 (drives around obstacles; the policy code of 247a20d is the same, refactored).
trials: 500
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem}
  - {map: grid3}
