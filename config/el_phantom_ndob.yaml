# PHANToM CTC + NDOB (eqs. 30-33, gain (32) with alpha = alpha_d nu_2)
scenario_runner:
  ros__parameters:
    base: el_phantom_base.yaml
    description: "PHANToM Omni joints 1+3, CTC + NDOB (Table 2/3, NDOB column)"
    checks:
      # deterministic in lockstep (identical in repeated runs); measured at 6 s and 18 s simulated, limits 1.25x the larger
      max_tracking_rms_joint1: 0.000147     # measured 0.000115-0.000117 rad
      max_tracking_rms_joint3: 0.000215     # measured 0.000168-0.000171 rad
      max_estimation_rms_joint1: 0.001      # measured 0.00078-0.00080 N m
      max_estimation_rms_joint3: 0.00034    # measured 0.00026-0.00027 N m
      min_disturbance_rms_joint3: 0.11      # the payload is there: measured 0.146-0.149 N m of lumped disturbance
    compare:
      # Table 2: the paper measured 2.0x (joint 1) and 3.7x (joint 3) against no DOB; ours are far larger (README).
      # Limits: 1/1.25 of the smaller of the 6 s and 18 s values.
      vs_nodob_joint1: {baseline: el_phantom_nodob, metric: tracking_rms_joint1, min_ratio: 27.0}    # measured 34.1-34.2x
      vs_nodob_joint3: {baseline: el_phantom_nodob, metric: tracking_rms_joint3, min_ratio: 440.0}   # measured 556-565x
      vs_ldob_joint1: {baseline: el_phantom_ldob, metric: tracking_rms_joint1, min_ratio: 30.0}      # measured 38.6-40.7x
      vs_ldob_joint3: {baseline: el_phantom_ldob, metric: tracking_rms_joint3, min_ratio: 75.0}      # measured 94-111x
      vs_velocity_ldob_joint1: {baseline: el_phantom_velocity_ldob, metric: tracking_rms_joint1, min_ratio: 15.0}  # 19.0-23.4x
      vs_velocity_ldob_joint3: {baseline: el_phantom_velocity_ldob, metric: tracking_rms_joint3, min_ratio: 2.3}   # 2.90x
phantom_controller:
  ros__parameters:
    observer: {type: ndob}
