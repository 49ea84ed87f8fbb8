trials: 500
seed: 2
base: {map: diem, policy: [passive, active], robot.navigator.evidence.pause_s: 0.5}
cells:
  - {}
