# The first 100 of the same trials with the passive policy and the original system beside it (e8dcee5; run as placement200-seed2-passive.yaml, renamed for its 100 trials).
trials: 100
seed: 2
base: {policy: passive}
cells:
  - {map: diem}
  - {map: grid3}
