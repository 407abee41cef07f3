# no DOB, N = 80, harmonic disturbance, plant stepping at delta (baseline)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "no DOB, N = 80, harmonic disturbance, plant stepping at delta (baseline)"
drmpc_controller:
  ros__parameters:
    observer: {type: none}
