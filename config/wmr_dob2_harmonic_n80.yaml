# DOB2, N = 80, harmonic disturbance, plant stepping at delta (default)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB2, N = 80, harmonic disturbance, plant stepping at delta (default)"
    checks:
      max_tracking_rms_m: 0.0052          # measured 0.0008-0.0034 (6 runs), limit 1.5x the largest
      max_estimation_rms_ratio: 0.022     # measured 0.0139-0.0145, limit 1.5x (issue: below 5 % of the amplitude)
    compare:
      baseline: wmr_nodob_harmonic_n80
      min_tracking_improvement: 9.5       # measured 14-61x (issue: >= 3x), limit 1/1.5 of the lowest
drmpc_controller:
  ros__parameters:
    observer: {type: dob2}
