# The conventional 4-channel law (61)-(62) without disturbance compensation
scenario_runner:
  ros__parameters:
    base: teleop_base.yaml
    description: "4-channel teleoperation without DOBs (Figs. 14-18, without DOB): the offset appears"
    checks:
      # Deterministic in lockstep; measured at 12 s and 30 s of simulated time, limits 1.25x around the values
      min_position_error_rms_settled: 0.1        # m: the offset appears (payload, +/-25 % models): measured 0.133
      max_position_error_rms_settled: 0.17
      max_force_error_rms: 6.0                   # N: measured 4.79 (12 s)
master_controller:
  ros__parameters:
    observer: {enabled: false}
slave_controller:
  ros__parameters:
    observer: {enabled: false}
