# Experiment 2 (seed 001 Sec. V-B): C-NRIC with torque limiting (23)-(27), the paper's bounds.
scenario_runner:
  ros__parameters:
    base: arm_egg_base.yaml
    description: "UR5-class arm, Experiment 2 (egg), C-NRIC torque limiting"
    checks:
      # deterministic in lockstep (identical in repeated runs); measured at the test length and at 14 s simulated,
      # limits 1.25x the larger value (lower bounds 0.8x the smaller)
      min_contact_time_s: 0.39              # s pressing on the egg: measured 0.50 (7 s) - 0.99 (14 s)
      max_contact_force_peak_n: 29.2        # N: measured 23.3, limit 1.25x; the crushing force is 30 N
      max_contact_broken: 0                 # the egg stays intact
      # beyond the tau_a bounds, relative to each joint's bound: the QP bounds the one-step prediction (19)-(20),
      # which misses ~K dt q_r'' (q_r'' is not measured): measured 0.022
      max_tau_a_bound_excess_ratio_max: 0.028
      max_phi_bound_excess_max: 1.0e-6      # solver tolerance: measured 3.7e-9
      min_lambda_min: -1.0e-8               # lambda* in [0, 1] (imposed explicitly, cnric.py): measured -1.8e-10 .. 1
      max_lambda_max: 1.00000001
      min_qp_active_fraction: 0.019         # measured 2.4 %
    timing_checks:                          # wall clock: reported, not part of the verdict (evaluation/checks.py)
      max_solve_time_p50_s: 7.5e-5             # QP solve in the node: measured 31 us median (benchmarks/bench_cnric.py for speed)
arm_controller:
  ros__parameters:
    mode: torque_limit
