# The seed's step to pi/3 on both joints (Section IV) with the state_feedback controller on the true state.
scenario_runner:
  ros__parameters:
    base: flexarm_base.yaml
    description: "flexible arm, step to pi/3, state_feedback"
    checks:
      # deterministic in lockstep (repeated runs identical); limits 1.25x the measured value (lower bounds 0.8x)
      max_settling_steps: 88          # measured 70
      max_overshoot_pct: 1.0          # measured 0
      min_state_constraint_excess: 0.056     # rad: the LQR breaks the 2 deg deflection bound (measured 0.0697)
      max_steady_offset_rad: 1.0e-6   # measured 7.8e-9
flexible_arm_controller:
  ros__parameters:
    controller: {type: state_feedback}
