# no DOB, N = 80, harmonic disturbance, plant stepping at delta (baseline)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "no DOB, N = 80, harmonic disturbance, plant stepping at delta (baseline)"
    checks:
      max_tracking_rms_m: 0.078           # the baseline: measured 0.049-0.052 (6 runs), limit 1.5x the largest
drmpc_controller:
  ros__parameters:
    observer: {type: none}
