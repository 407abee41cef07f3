# DOB1, N = 8, harmonic, plant stepping at delta/5 (Extension 2: asynchronous)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 8, harmonic, plant stepping at delta/5 (Extension 2: asynchronous)"
    checks:
      max_estimation_rms_ratio: 0.5
wmr_plant:
  ros__parameters:
    step_period: 0.01
    integration_substeps: 2
drmpc_controller:
  ros__parameters:
    horizon_steps: 8
    observer: {type: dob1}
