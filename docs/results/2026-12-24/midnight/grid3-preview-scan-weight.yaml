# GRID3 at the stock preview with the scans weighed less: each scan's log-likelihood as 2 returns instead
# of 4, or a scan fused every 0.5 m instead of 0.25 m. The default cell is pgrid3 (the same trials).
trials: 500
seed: 2
base: {map: grid3, policy: active, no_baseline: true, camera_profile: tb4-preview}
cells:
  - {robot.estimator.common.scan.effective_beams: 2}
  - {robot.estimator.common.scan.min_d: 0.5}
