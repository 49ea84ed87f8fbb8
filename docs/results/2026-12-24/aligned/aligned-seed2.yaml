# Exploration at 287e5c2 + the aligned_drives option (default off): drives along the map's headings as the heaviest hypothesis sees them, on the first 200 headline trials.
trials: 200
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem, robot.navigator.evidence.aligned_drives: true}
  - {map: grid3, robot.navigator.evidence.aligned_drives: true}
