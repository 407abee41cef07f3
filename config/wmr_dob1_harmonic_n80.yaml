# DOB1, N = 80, harmonic disturbance, plant stepping at delta
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 80, harmonic disturbance, plant stepping at delta"
    checks:
      max_tracking_rms_m: 0.0145          # measured 0.0063-0.0095 (6 runs), limit 1.5x the largest
      max_estimation_rms_ratio: 0.087     # measured 0.054-0.058, limit 1.5x: DOB1 lags a harmonic (seed)
    compare:
      baseline: wmr_nodob_harmonic_n80
      min_tracking_improvement: 3.5       # measured 5.4-7.9x (issue: better than no DOB), limit 1/1.5 of the lowest
drmpc_controller:
  ros__parameters:
    observer: {type: dob1}
