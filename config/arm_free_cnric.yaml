# Free motion (seed 001 Fig. 5, free-motion parts): every joint moving, no obstacle; C-NRIC with the e_nr
# bounds of Experiment 1 must track within 1e-3 rad RMS per joint with the QP inactive (mu* = 0).
scenario_runner:
  ros__parameters:
    base: arm_base.yaml
    description: "UR5-class arm, free motion, C-NRIC e_nr bounds (QP inactive)"
    checks:
      # deterministic in lockstep (identical in repeated runs); measured at the test length and at 14 s simulated,
      # limits 1.25x the larger value (lower bounds 0.8x the smaller)
      max_tracking_rms_worst_joint: 4.2e-4   # rad after the transient: measured 3.0e-4 (6 s) - 3.3e-4 (14 s) (issue: 1e-3)
      max_e_nr_max_abs: 5.8e-4               # rad: measured 4.5e-4 - 4.7e-4
      max_e_nr_bound_excess_max: 0.0         # never at the 0.005 rad bound
      max_gtmu_max_abs: 1.0e-6               # N m: mu* = 0 throughout (measured exactly 0)
      max_tau_a_peak: 1.08                   # N m: measured 0.84 - 0.86
    timing_checks:                          # wall clock: reported, not part of the verdict (evaluation/checks.py)
      max_solve_time_p50_s: 4.0e-5             # QP solve in the node: measured 15 us median (benchmarks/bench_cnric.py for speed)
arm_plant:
  ros__parameters:
    initial_position: [0.3, -1.4, 1.85, -1.27, -1.27, 0.4]   # = q_d(0)
arm_controller:
  ros__parameters:
    mode: enr_bounds
    reference:                       # q_d = offset + amplitude cos(w t): starts at rest
      offsets: [0.0, -1.6, 1.6, -1.57, -1.57, 0.0]
      amplitudes: [0.3, 0.2, 0.25, 0.3, 0.3, 0.4]
      frequencies: [0.785, 0.785, 1.047, 1.047, 1.257, 1.257]
      phases: [1.5707963267948966]
