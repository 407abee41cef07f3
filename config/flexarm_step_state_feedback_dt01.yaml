# As flexarm_step_state_feedback at the seed's sample time 0.1 s (N = 11, the seed's horizon). The second flexible mode
# (9.2 Hz) is above this sampling's Nyquist frequency (5 Hz): the constraints hold at the samples only, the
# deflection between them is larger (README: the sample time both ways).
scenario_runner:
  ros__parameters:
    base: flexarm_step_state_feedback.yaml
    description: "flexible arm, step to pi/3, state_feedback at the seed's 0.1 s"
    checks:
      # deterministic in lockstep (repeated runs identical); limits 1.25x the measured value (lower bounds 0.8x)
      max_settling_steps: 18          # measured 14 (the seed: 25)
      max_overshoot_pct: 1.0          # measured 0
flexible_arm_plant:
  ros__parameters:
    control_period: 0.1
flexible_arm_controller:
  ros__parameters:
    control_period: 0.1
    mpc: {horizon: 11}
