# PHANToM CTC + velocity_ldob (Table 2/3 baseline column)
scenario_runner:
  ros__parameters:
    base: el_phantom_base.yaml
    description: "PHANToM Omni joints 1+3, CTC + velocity-based linear DOB of [60] (g_reac = 100)"
    checks:
      # deterministic in lockstep (identical in repeated runs); measured at 6 s and 18 s simulated, limits 1.25x the larger
      max_tracking_rms_joint1: 0.0034       # measured 0.0022-0.0027 rad
      max_tracking_rms_joint3: 0.00062      # measured 0.00049-0.00050 rad
      max_estimation_rms_joint1: 0.006      # measured 0.0042-0.0048 N m
      max_estimation_rms_joint3: 0.0014     # measured 0.00108-0.00112 N m
    compare:
      vs_nodob_joint1: {baseline: el_phantom_nodob, metric: tracking_rms_joint1, min_ratio: 1.17}   # measured 1.47-1.80x
      vs_nodob_joint3: {baseline: el_phantom_nodob, metric: tracking_rms_joint3, min_ratio: 150.0}  # measured 191-195x
phantom_controller:
  ros__parameters:
    observer: {type: velocity_ldob}
