# A 640x480 stream at 69 degrees: what earlier versions of this project assumed everywhere; kept for comparison
# and for cameras that publish VGA.
name: vga
description: a 640x480 camera at 69 deg, 30 Hz (the project's earlier assumption)
width: 640
height: 480
hfov_deg: 69.0
fps: 30.0
process_hz: 15.0
exposure_s: 0.02
latency_s: 0.05
mount_height_m: 0.25
image_topic: /camera/image_raw
blur_sigma_px: 0.6
noise_sigma: 4.0
lighting_gradient: 0.3
contrast: 0.8
jpeg_quality: 80
