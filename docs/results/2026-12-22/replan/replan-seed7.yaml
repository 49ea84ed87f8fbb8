# Run at bdbdddd plus the replanning change, when replan_bits defaulted to 0.0: the rows' cells "map-diem" and
# "map-grid3" are replan_bits 0.0 (stated below, so that a rerun at a later default gives the same cells).
trials: 100
seed: 7
base: {policy: active, no_baseline: true}
cells:
  - {map: diem, robot.navigator.evidence.replan_bits: 0.0}
  - {map: diem, robot.navigator.evidence.replan_bits: 0.5}
  - {map: diem, robot.navigator.evidence.replan_bits: 1.0}
  - {map: grid3, robot.navigator.evidence.replan_bits: 0.0}
  - {map: grid3, robot.navigator.evidence.replan_bits: 0.5}
  - {map: grid3, robot.navigator.evidence.replan_bits: 1.0}
