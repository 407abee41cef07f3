# DOB1, N = 80, harmonic disturbance, plant stepping at delta
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 80, harmonic disturbance, plant stepping at delta"
    checks:
      max_estimation_rms_ratio: 0.5       # DOB1 lags a harmonic: bounded, reported
    compare:
      baseline: wmr_nodob_harmonic_n80
      min_tracking_improvement: 1.0       # issue: better than no DOB
drmpc_controller:
  ros__parameters:
    observer: {type: dob1}
