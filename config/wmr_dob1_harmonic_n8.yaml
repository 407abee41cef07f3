# DOB1, N = 8 (Extension 1), harmonic, plant stepping at delta
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 8 (Extension 1), harmonic, plant stepping at delta"
    checks:
      max_estimation_rms_ratio: 0.5
drmpc_controller:
  ros__parameters:
    horizon_steps: 8
    observer: {type: dob1}
