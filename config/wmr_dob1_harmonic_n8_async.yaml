# DOB1, N = 8, harmonic, plant stepping at delta/5 (Extension 2: asynchronous)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 8, harmonic, plant stepping at delta/5 (Extension 2: asynchronous)"
    checks:
      max_tracking_rms_m: 0.014           # measured 0.0067-0.0091 (6 runs), limit 1.5x the largest
      max_estimation_rms_ratio: 0.087     # measured 0.056-0.058, limit 1.5x
wmr_plant:
  ros__parameters:
    step_period: 0.01
    integration_substeps: 2
drmpc_controller:
  ros__parameters:
    horizon_steps: 8
    observer: {type: dob1}
