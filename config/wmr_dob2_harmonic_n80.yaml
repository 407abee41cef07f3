# DOB2, N = 80, harmonic disturbance, plant stepping at delta (default)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB2, N = 80, harmonic disturbance, plant stepping at delta (default)"
    checks:
      max_estimation_rms_ratio: 0.05      # issue: below 5 % of the disturbance amplitude
    compare:
      baseline: wmr_nodob_harmonic_n80
      min_tracking_improvement: 3.0       # issue: >= 3x smaller RMS tracking error than no DOB
drmpc_controller:
  ros__parameters:
    observer: {type: dob2}
