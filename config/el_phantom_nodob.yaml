# PHANToM CTC + none (Table 2/3 column)
scenario_runner:
  ros__parameters:
    base: el_phantom_base.yaml
    description: "PHANToM Omni joints 1+3, CTC, no DOB (Table 2 baseline column)"
    checks:
      # The baseline (deterministic in lockstep: identical in repeated runs; measured at 6 s and 18 s of simulated time,
      # limits 1.25x the larger value)
      max_tracking_rms_joint1: 0.005        # measured 0.0039-0.0040 rad
      max_tracking_rms_joint3: 0.121        # measured 0.094-0.097 rad
phantom_controller:
  ros__parameters:
    observer: {type: none}
