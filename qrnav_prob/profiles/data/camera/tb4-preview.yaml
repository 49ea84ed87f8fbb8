# The stock TurtleBot4 preview (oakd_pro.yaml: i_preview_size 250, i_keep_preview_aspect_ratio true): DepthAI crops
# the 16:9 stream to a square and scales it to 250x250, so the horizontal field of view is the 16:9 stream's
# vertical one, 2 atan(tan(33 deg) * 9 / 16) = 40.1 deg.
name: tb4-preview
description: TurtleBot4 OAK-D Pro stock preview, 250x250 (square crop of the 66 deg 16:9 stream), 30 Hz
width: 250
height: 250
hfov_deg: 40.1
fps: 30.0
process_hz: 15.0
exposure_s: 0.02
latency_s: 0.05
mount_height_m: 0.25
image_topic: /oakd/rgb/preview/image_raw
blur_sigma_px: 0.6
noise_sigma: 4.0
lighting_gradient: 0.3
contrast: 0.8
jpeg_quality: 80
