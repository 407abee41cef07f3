# Bad input on the output MPC's path (for the tests and the suite): two consecutive samples of the joint-angle
# sensor arrive as NaN (and the state topic with them) under 60 dB noise. The observer coasts on its model
# over them (event 'predicted'), the controller keeps answering from the predicted estimate; the step settles
# as without the fault. 3 s simulated.
scenario_runner:
  ros__parameters:
    base: flexarm_step_output_mpc.yaml
    description: "flexible arm, output MPC, two NaN samples at 1.0 s under 60 dB noise"
    checks:
      max_settling_steps: 77          # as the 60 dB run without the fault (measured 76)
      max_state_constraint_excess: 7.3e-4   # as the 60 dB run
      min_vf_decrease_in_xf_fraction: 0.0
      max_steady_offset_rad: 1.0e-3   # the 3 s run ends 1.5 s after settling: measured 1.2e-4
flexible_arm_plant:
  ros__parameters:
    noise: {snr_db: 60.0}
    fault: {nan_samples: [50, 51]}
    sim_duration_s: 3.0
