# `qrnav demo --map grid3`: from G heading WEST, lifted at 40 s and put down north of the centre facing east.
name: demo-grid3
map: grid3
start: G/WEST
max_time_s: 900
kidnap:
  kidnaps: 1
  at_s: 40.0
  lift_min_s: 5.0
  lift_max_s: 5.0
  put_down_pose: [10.0, 13.0, 17.2]
world:
  camera: analytic
  camera_profile: tb4-720p
  odometry: drift-5pct
robot:
  camera:
    profile: tb4-720p
