# DOB1, N = 8 (Extension 1), harmonic, plant stepping at delta
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 8 (Extension 1), harmonic, plant stepping at delta"
    checks:
      max_tracking_rms_m: 0.018           # measured 0.0080-0.0120 (6 runs), limit 1.5x the largest
      max_estimation_rms_ratio: 0.087     # measured 0.054-0.058, limit 1.5x: DOB1 lags a harmonic (seed)
drmpc_controller:
  ros__parameters:
    horizon_steps: 8
    observer: {type: dob1}
