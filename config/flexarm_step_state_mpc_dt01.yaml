# As flexarm_step_state_mpc at the seed's sample time 0.1 s (N = 11, the seed's horizon). The second flexible mode
# (9.2 Hz) is above this sampling's Nyquist frequency (5 Hz): the constraints hold at the samples only, the
# deflection between them is larger (README: the sample time both ways).
scenario_runner:
  ros__parameters:
    base: flexarm_step_state_mpc.yaml
    description: "flexible arm, step to pi/3, state_mpc at the seed's 0.1 s"
    checks:
      # deterministic in lockstep (repeated runs identical); limits 1.25x the measured value (lower bounds 0.8x)
      max_settling_steps: 19          # measured 15 (the seed: 22)
      max_overshoot_pct: 1.0          # measured 0
      max_state_constraint_excess: 1.0e-6    # at the samples: measured 2.5e-13
      min_vf_decrease_in_xf_fraction: 1.0    # measured 1.0 (55 samples)
      max_value_decrease_excess_rel: 1.0e-6  # measured 4.6e-13
      max_state_constraint_excess_intersample: 1.0   # between the samples: 4.9e-3 rad measured (14 % of the bound; README)
flexible_arm_plant:
  ros__parameters:
    control_period: 0.1
flexible_arm_controller:
  ros__parameters:
    control_period: 0.1
    mpc: {horizon: 11}
