# As replan-seed7.yaml; the rows' cell "map-diem_camera_profile-tb4-preview" is replan_bits 0.0.
trials: 100
seed: 7
base: {policy: active, no_baseline: true}
cells:
  - {map: diem, robot.navigator.evidence.replan_bits: 0.25}
  - {map: grid3, robot.navigator.evidence.replan_bits: 0.25}
  - {map: diem, camera_profile: tb4-preview, robot.navigator.evidence.replan_bits: 0.0}
  - {map: diem, camera_profile: tb4-preview, robot.navigator.evidence.replan_bits: 0.5}
