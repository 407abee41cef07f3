# Experiment 2 (seed 001 Sec. V-B): C-NRIC with torque limiting (23)-(27), the paper's bounds.
scenario_runner:
  ros__parameters:
    base: arm_egg_base.yaml
    description: "UR5-class arm, Experiment 2 (egg), C-NRIC torque limiting"
    checks:
      min_contact_time_s: 0.3               # it did press on the egg (~1 s in 20 s; a run that missed it must not pass)
      max_contact_force_peak_n: 30.0        # below the crushing force
      # beyond the tau_a bounds, relative to each joint's bound: the QP bounds the one-step prediction (19)-(20),
      # which misses ~K dt q_r'' (q_r'' is not measured); measured 0.27-0.41 N m, 5 % of a bound, in contact
      max_tau_a_bound_excess_ratio_max: 0.1
      max_phi_bound_excess_max: 1.0e-6
arm_controller:
  ros__parameters:
    mode: torque_limit
