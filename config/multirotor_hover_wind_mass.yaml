# Hover under wind and a 20 % mass error (multirotor_wind_mass_base.yaml), offset-free linear MPC with the
# embedded observer. Issue: steady position offset below 1 cm with the observer, visibly larger without.
scenario_runner:
  ros__parameters:
    base: multirotor_wind_mass_base.yaml
    description: "quadrotor hover, wind + 20 % mass error, linear MPC + disturbance observer"
    checks:
      max_steady_offset_m: 0.01       # issue: < 1 cm
      max_observer_replay_max_abs_diff: 1.0e-9   # the observer re-run on the bag (deterministic)
    compare:
      vs_no_observer: {baseline: multirotor_hover_wind_mass_nodob, metric: steady_offset_m, min_ratio: 10.0}
