# Run at fe50c1c.
# The evidence policy's view: where the profile's reader decodes view_frame_p of single frames (0.9: the
# estimators' confident view, the default). Exploration seed 7 (no headline uses it), 100 trials per cell.
trials: 100
seed: 7
base: {policy: active, no_baseline: true}
cells:
  - {map: diem, robot.navigator.evidence.view_frame_p: 0.9}
  - {map: diem, robot.navigator.evidence.view_frame_p: 0.5}
  - {map: diem, robot.navigator.evidence.view_frame_p: 0.3}
  - {map: grid3, robot.navigator.evidence.view_frame_p: 0.9}
  - {map: grid3, robot.navigator.evidence.view_frame_p: 0.5}
  - {map: grid3, robot.navigator.evidence.view_frame_p: 0.3}
