# The output MPC under measurement noise at the seed's SNR of 60 dB (Fig. 8): sigma = (pi/3) / 10^(60/20) rad
# on each joint angle; the observer is the nominal design (tuned for 80 dB).
scenario_runner:
  ros__parameters:
    base: flexarm_step_output_mpc.yaml
    description: "flexible arm, step to pi/3, output MPC, noise at 60 dB"
    checks:
      max_settling_steps: 77          # issue: settling unchanged within one step (nominal 76; measured 76)
      max_ringing_std_rad: 1.09e-3     # std of the true angles after 3 s: measured 8.70e-4, limit 1.25x
      max_steady_offset_rad: 1.12e-4   # measured 9.0e-5, limit 1.25x
      max_state_constraint_excess: 7.3e-4   # the noisy estimate near the deflection bound: measured 5.8e-4
      min_vf_decrease_in_xf_fraction: 0.0    # not asked: the noise (not the stage cost) moves the state near x_r
flexible_arm_plant:
  ros__parameters:
    noise: {snr_db: 60.0}
