# The seed's step with the output-feedback offset-free MPC (eqs. 16-22): the observer as its own node, the target
# selection each step; nominal (no noise, no load: the seed's Fig. 7).
scenario_runner:
  ros__parameters:
    base: flexarm_base.yaml
    description: "flexible arm, step to pi/3, output MPC (observer node), nominal"
    nodes: [flexible_arm_observer, flexible_arm_controller, flexible_arm_plant]
    checks:
      # deterministic in lockstep; limits 1.25x the measured value
      max_settling_steps: 95          # measured 76 (= the state MPC: the seed's Fig. 7)
      max_overshoot_pct: 1.0          # measured 0
      max_state_constraint_excess: 1.0e-6    # measured 6.0e-10
      min_vf_decrease_in_xf_fraction: 1.0    # measured 1.0
      max_steady_offset_rad: 1.0e-6   # measured 1.2e-8
      max_observer_replay_max_abs_diff: 1.0e-12
flexible_arm_controller:
  ros__parameters:
    controller: {type: output_mpc}
