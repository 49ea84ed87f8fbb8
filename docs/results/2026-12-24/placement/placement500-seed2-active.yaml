# The seed-2 headline trials at e8dcee5: the world's signs sit off the map's poses (5 / 2 cm, 2 deg), and the
# sighting model holds a sign's placement error (sign_position_sigma_m 0.05). Active policy, ours only.
trials: 500
seed: 2
base: {policy: active, no_baseline: true}
cells:
  - {map: diem}
  - {map: grid3}
