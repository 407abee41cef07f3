# As flexarm_load_output_mpc with an observer of x only (no disturbance states): the design without the
# offset-free augmentation, which the load leaves with a steady offset. (Based on flexarm_base.yaml, not on the
# output MPC's scenario: none of that run's limits hold here.)
scenario_runner:
  ros__parameters:
    base: flexarm_base.yaml
    description: "flexible arm, step + constant load, output MPC without disturbance states"
    nodes: [flexible_arm_observer, flexible_arm_controller, flexible_arm_plant]
    checks:
      min_settled: 0                  # it does not settle into the 1 % band: the offset is what this run shows
      min_steady_offset_rad: 0.17     # the offset without disturbance states: measured 0.221 rad, bound 0.8x
      max_observer_replay_max_abs_diff: 1.0e-12
flexible_arm_plant:
  ros__parameters:
    load: {deflection: [0.001, 0.001]}
    sim_duration_s: 10.0
flexible_arm_controller:
  ros__parameters:
    controller: {type: output_mpc}
    observer: {disturbance_model: none}
