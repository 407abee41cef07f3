# DOB2, N = 8 (Extension 1: short horizon), harmonic, plant stepping at delta
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB2, N = 8 (Extension 1: short horizon), harmonic, plant stepping at delta"
    checks:
      max_tracking_rms_m: 0.006           # measured 0.0011-0.0039 (6 runs), limit 1.5x the largest
      max_estimation_rms_ratio: 0.0225    # measured 0.0138-0.0150, limit 1.5x (issue: < 5 %)
drmpc_controller:
  ros__parameters:
    horizon_steps: 8
    observer: {type: dob2}
