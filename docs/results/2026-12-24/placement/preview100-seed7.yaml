# The stock 250x250 preview at e8dcee5 (signs off the map's poses in the world; the placement term in the model).
trials: 100
seed: 7
base: {map: diem, camera_profile: tb4-preview, policy: active, no_baseline: true}
cells:
  - {}
