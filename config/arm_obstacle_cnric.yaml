# Experiment 1 (seed 001 Sec. V-A): the base sweep drives the finger into a wall; C-NRIC bounds e_nr.
scenario_runner:
  ros__parameters:
    base: arm_wall_base.yaml
    description: "UR5-class arm, Experiment 1 (wall), C-NRIC e_nr bounds"
    checks:
      # deterministic in lockstep (identical in repeated runs); measured at the test length and at 14 s simulated,
      # limits 1.25x the larger value (lower bounds 0.8x the smaller)
      min_contact_time_s: 1.0               # s against the wall: measured 1.42 (8 s) - 2.46 (14 s)
      max_e_nr_bound_excess_max: 1.6e-6     # rad beyond 0.005: the one-step prediction's error (arm_checks.py): measured
                                            # 1.05e-6, limit 1.5x (a micro-quantity)
      min_qp_active_fraction: 0.077         # the constraint worked: measured 9.6-11.6 % of the ticks
      max_contact_force_peak_n: 57.0        # N: measured 45.4 (NRIC: 157)
      max_tau_a_peak: 26.2                  # N m: measured 20.9 (NRIC: 69)
      max_tracking_rms_joint6: 6.3e-5       # rad: the joint the wall does not load still tracks (measured 3.6e-5 - 5.0e-5)
    compare:
      contact_force_vs_nric: {baseline: arm_obstacle_nric, metric: contact_force_peak_n, min_ratio: 2.75}   # measured 3.47x
      tau_a_vs_nric: {baseline: arm_obstacle_nric, metric: tau_a_peak, min_ratio: 2.6}                      # measured 3.30x
    timing_checks:                          # wall clock: reported, not part of the verdict (evaluation/checks.py)
      max_solve_time_p50_s: 4.0e-5             # QP solve in the node: measured 16 us median (benchmarks/bench_cnric.py for speed)
arm_controller:
  ros__parameters:
    mode: enr_bounds
