# DOB2, N = 8 (Extension 1: short horizon), harmonic, plant stepping at delta
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB2, N = 8 (Extension 1: short horizon), harmonic, plant stepping at delta"
    checks:
      max_estimation_rms_ratio: 0.05
drmpc_controller:
  ros__parameters:
    horizon_steps: 8
    observer: {type: dob2}
