# The seed's constant load disturbance (eq. 28, Figs. 9-10): link load torques that deflect each link by
# 0.001 rad at rest, from t = 0; the simulation extended to 10 s as in the seed. Offset-free design: the
# observer estimates the load, the target selection cancels it.
scenario_runner:
  ros__parameters:
    base: flexarm_step_output_mpc.yaml
    description: "flexible arm, step + constant load, offset-free output MPC"
    checks:
      # deterministic in lockstep; limits 1.25x the measured value
      max_steady_offset_rad: 1.0e-6   # issue: zero offset (measured 2.4e-13; the encoder resolves 1.5e-5 rad)
      max_settling_steps: 94          # measured 75
      max_d_convergence_s: 0.6        # |d_hat - d| within 10 % of |d| from 0.48 s on (the seed: ~6 s)
      max_d_error_final: 1.0e-6       # N m: measured 3e-13
      max_state_constraint_excess: 2.0e-4    # the load deflects the links before d_hat has converged: measured 1.6e-4
      min_vf_decrease_in_xf_fraction: 0.0    # not asked: the target moves while d_hat converges (measured 0.92)
    compare:
      vs_no_disturbance_model: {baseline: flexarm_load_output_mpc_no_dob, metric: steady_offset_rad, min_ratio: 10.0}
flexible_arm_plant:
  ros__parameters:
    load: {deflection: [0.001, 0.001]}
    sim_duration_s: 10.0
