# The seed's step to pi/3 on both joints (Section IV) with the state_mpc controller on the true state.
scenario_runner:
  ros__parameters:
    base: flexarm_base.yaml
    description: "flexible arm, step to pi/3, state_mpc"
    checks:
      # deterministic in lockstep (repeated runs identical); limits 1.25x the measured value (lower bounds 0.8x)
      max_settling_steps: 95          # measured 76 (1.52 s: the deflection bound slows the step; state feedback 70)
      max_overshoot_pct: 1.0          # measured 0
      max_state_constraint_excess: 1.0e-6    # rad at the samples: measured 6.0e-10 (the QP's tolerance)
      max_state_constraint_excess_intersample: 4.4e-4   # rad between samples: measured 3.5e-4
      min_vf_decrease_in_xf_fraction: 1.0    # eq. 25 in X_f on every sample (measured 1.0 on 275)
      max_value_decrease_excess_rel: 1.0e-6  # V_N(x+) - V_N(x) + l(x, u), of V_N(0): measured 1.5e-9
      max_steady_offset_rad: 1.0e-6   # measured 1.2e-8
    compare:
      deflection_vs_state_feedback: {baseline: flexarm_step_state_feedback, metric: state_constraint_excess, min_ratio: 1.0e+6}   # 0.0697 / 6.0e-10 = 1.2e8
      settling_vs_state_feedback: {baseline: flexarm_step_state_feedback, metric: settling_steps, min_ratio: 0.74}   # 70 / 76 = 0.92: at most 1.25x slower
      intersample_vs_seed_period: {baseline: flexarm_step_state_mpc_dt01, metric: state_constraint_excess_intersample, min_ratio: 11.0}   # 4.9e-3 / 3.5e-4 = 14.2
flexible_arm_controller:
  ros__parameters:
    controller: {type: state_mpc}
