# DOB2, N = 80, harmonic disturbance: the observer as its own node (wmr_observer), the controller using its
# estimate of the odometry sample it controls from (observer.mode: node). Same plant, gains and thresholds
# as wmr_dob2_harmonic_n80 (its base), so the two runs compare the one extra hop.
scenario_runner:
  ros__parameters:
    base: wmr_dob2_harmonic_n80.yaml
    description: "DOB2, N = 80, harmonic disturbance, observer as its own node"
    nodes: [drmpc_controller, wmr_observer, wmr_plant, virtual_leader]   # stopped in this order too: the
                                          # controller before the observer it depends on
    compare:
      baseline: wmr_nodob_harmonic_n80
      min_tracking_improvement: 9.5       # as wmr_dob2_harmonic_n80
drmpc_controller:
  ros__parameters:
    observer: {type: dob2, mode: node}
wmr_observer:
  ros__parameters:
    control_period: 0.05                  # the controller's delta (DOB2 is discretised with it)
    observer:
      type: dob2
      dob1_gain: 10.0
      dob2_frequencies: [1.0, 2.0]
      dob2_poles: [-2.0, -2.5, -3.0, -3.5]
