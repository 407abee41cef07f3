# PHANToM CTC + ldob (Table 2/3 baseline column)
scenario_runner:
  ros__parameters:
    base: el_phantom_base.yaml
    description: "PHANToM Omni joints 1+3, CTC + linear DOB of Fig. 3 (L_d = 1)"
    checks:
      # deterministic in lockstep (identical in repeated runs); measured at 6 s and 18 s simulated, limits 1.25x the larger
      max_tracking_rms_joint1: 0.0058       # measured 0.0045-0.0047 rad
      max_tracking_rms_joint3: 0.024        # measured 0.016-0.019 rad
      max_estimation_rms_joint1: 0.0112     # measured 0.0082-0.0090 N m
      max_estimation_rms_joint3: 0.039      # measured 0.028-0.031 N m
    compare:
      vs_nodob_joint3: {baseline: el_phantom_nodob, metric: tracking_rms_joint3, min_ratio: 4.0}   # measured 5.1-5.9x
phantom_controller:
  ros__parameters:
    observer: {type: ldob}
