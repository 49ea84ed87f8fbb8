trials: 500
seed: 2
base: {policy: active, no_baseline: true, robot.navigator.evidence.replan_bits: 0.0}
cells:
  - {map: diem}
  - {map: grid3}
