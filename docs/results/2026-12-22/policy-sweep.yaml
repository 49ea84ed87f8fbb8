trials: 100
seed: 7
base: {map: diem, policy: active, no_baseline: true}
cells:
  - {}
  - {robot.navigator.evidence.overhead_s: 1.0}
  - {robot.navigator.evidence.pause_s: 0.5}
  - {robot.navigator.evidence.hypotheses: 512}
