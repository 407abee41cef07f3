# Experiment 1 (seed 001 Sec. V-A): the base sweep drives the finger into a wall; C-NRIC bounds e_nr.
scenario_runner:
  ros__parameters:
    base: arm_wall_base.yaml
    description: "UR5-class arm, Experiment 1 (wall), C-NRIC e_nr bounds"
    checks:
      min_contact_time_s: 0.5               # the wall was reached (a run that missed it must not pass)
      max_e_nr_bound_excess_max: 5.0e-4     # rad beyond 0.005: the one-step prediction's error (arm_checks.py)
      max_tracking_rms_joint6: 1.0e-3       # the joint the wall does not load still tracks
    compare:
      contact_force_vs_nric: {baseline: arm_obstacle_nric, metric: contact_force_peak_n, min_ratio: 2.0}
      tau_a_vs_nric: {baseline: arm_obstacle_nric, metric: tau_a_peak, min_ratio: 2.0}
arm_controller:
  ros__parameters:
    mode: enr_bounds
