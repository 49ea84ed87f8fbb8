# `qrnav demo`: one mission on DIEM from A heading WEST, lifted at 60 s and put down in the top corridor between
# E and G, facing north-east; the signs from there lead to G.
name: demo-diem
map: diem
start: A/WEST
max_time_s: 900
kidnap:
  kidnaps: 1
  at_s: 60.0
  lift_min_s: 5.0
  lift_max_s: 5.0
  put_down_pose: [16.0, -6.0, 68.75]
world:
  camera: analytic
  camera_profile: tb4-720p
  odometry: drift-5pct
robot:
  camera:
    profile: tb4-720p
