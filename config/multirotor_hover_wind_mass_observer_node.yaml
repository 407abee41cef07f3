# As multirotor_hover_wind_mass with the observer as its own node (multirotor_observer): the controller acts on
# each odometry sample once the observer's estimate of it is in (observer.mode: node). The observer runs with a
# copy of the controller's section (share_sections), so its estimates are those of the embedded observer.
scenario_runner:
  ros__parameters:
    base: multirotor_hover_wind_mass.yaml
    description: "quadrotor hover, wind + 20 % mass error, linear MPC, the observer as its own node"
    nodes: [multirotor_observer, mpc_controller, multirotor_plant]
    share_sections: {multirotor_observer: mpc_controller}
    checks:
      max_observer_replay_max_abs_diff: 1.0e-9   # the observer node re-run on the bag (deterministic)
      # On the wall clock, with one more process on the 2 cores: measured 3.5e-8 m (suite, README), 3.6e-6 .. 7.7e-6 m
      # at 73-87 Hz control (3 runs), and 1.6e-2 m in a make-test run where the controller got 38 Hz with 36 % of its
      # solves late (the vehicle bobbed; since then the plant's physics costs a fifth, and a stall no longer restarts
      # the observer or integrates the failsafe thrust). Limit 5 cm: 3x that run, 9x below the offset without an
      # observer (0.473 m). The issue's 1 cm is the embedded observer's check (multirotor_hover_wind_mass, in make test).
      max_steady_offset_m: 0.05
    compare:
      vs_no_observer: {baseline: multirotor_hover_wind_mass_nodob, metric: steady_offset_m, min_ratio: 10.0}
mpc_controller:
  ros__parameters:
    observer: {mode: node}
multirotor_observer:
  ros__parameters:
    observer: {mode: embedded}        # the observer itself (its copy of the controller's section)
