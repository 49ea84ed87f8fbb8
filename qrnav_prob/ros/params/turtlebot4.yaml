# qrnav_prob ROS 2 parameters for the TurtleBot4 (defaults mirror the core's config dataclasses).
qrnav_camera:
  ros__parameters:
    image_topic: /oakd/rgb/preview/image_raw
    compressed: false
    sign_size_m: 0.20          # printed side of the code
    hfov_deg: 69.0             # OAK-D RGB
    repeat_window_s: 15.0      # the original's debounce
    nosignal_hold_s: 3.0
    consensus_frames: 2
    process_hz: 15.0
qrnav_navigator:
  ros__parameters:
    map: diem                  # built-in name or a path to a map file
    estimator: pf              # pf (particle filter) | fg (factor graph, gtsam) | exact (grid, slow)
    n_particles: 2000
    random_seed: 0
    confidence_threshold: 0.97  # act on the belief only at or above this probability
    frame_id: map
    tick_hz: 10.0
    particles_hz: 2.0
    goal_tolerance_m: 0.3
    start_mission: true
