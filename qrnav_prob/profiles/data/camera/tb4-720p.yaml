# The OAK-D Pro colour stream as the stock TurtleBot4 config publishes it (turtlebot4 oakd_pro.yaml: i_width 1280,
# i_height 720, i_fps 30); horizontal field of view 66 degrees. The profile to run on the robot.
name: tb4-720p
description: TurtleBot4 OAK-D Pro colour stream, 1280x720 at 30 Hz, 66 deg (stock i_width/i_height/i_fps)
width: 1280
height: 720
hfov_deg: 66.0
fps: 30.0
process_hz: 15.0
exposure_s: 0.02
latency_s: 0.05
mount_height_m: 0.25
image_topic: /oakd/rgb/image_raw
blur_sigma_px: 0.6
noise_sigma: 4.0
lighting_gradient: 0.3
contrast: 0.8
jpeg_quality: 80
