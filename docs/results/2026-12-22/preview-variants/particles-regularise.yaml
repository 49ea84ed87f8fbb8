trials: 100
seed: 3
base: {map: diem, camera_profile: tb4-preview, no_baseline: true}
cells:
  - {robot.estimator.pf.n_particles: 4000}
  - {robot.estimator.pf.regularise: false}
