# The kidnap-recovery experiment: a random start, one lift during the mission (after 15-85% of the route still
# to drive), held 3-8 s, put down anywhere in free space with any heading; the stock TurtleBot4 camera stream and
# Create 3-like odometry (5% of distance).
name: kidnap-turngate
map: diem
start: random
max_time_s: 900
kidnap:
  kidnaps: 1
  lift_share_min: 0.15
  lift_share_max: 0.85
  put_down: free
  announced: true
world:
  camera: analytic
  camera_profile: tb4-720p
  odometry: drift-5pct
  static_obstacles: 3
  moving_obstacles: 2
robot:
  camera:
    profile: tb4-720p
  odometry_profile: drift-5pct
  estimator:
    common:
      sighting_min_d: 0.25
      sighting_min_a: 0.1
