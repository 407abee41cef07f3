scenario_runner:
  ros__parameters:
    base: arm_wall_base.yaml
    description: "UR5-class arm, Experiment 1 (wall), plain NRIC"
    checks:
      # deterministic in lockstep (identical in repeated runs); measured at the test length and at 14 s simulated,
      # limits 1.25x the larger value (lower bounds 0.8x the smaller)
      # what the paper reports for NRIC: blocked, e_nr and tau_a grow
      min_contact_time_s: 1.0               # s: measured 1.50 (8 s)
      min_contact_force_peak_n: 126.0       # N: measured 157.5
      min_tau_a_peak: 55.0                  # N m: measured 69.0
      min_e_nr_max_abs: 0.0296              # rad: measured 0.0370 (C-NRIC: 0.005)
arm_controller:
  ros__parameters:
    mode: nric
