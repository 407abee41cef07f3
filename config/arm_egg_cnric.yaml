# Experiment 2 (seed 001 Sec. V-B): C-NRIC with torque limiting (23)-(27), the paper's bounds.
scenario_runner:
  ros__parameters:
    base: arm_egg_base.yaml
    description: "UR5-class arm, Experiment 2 (egg), C-NRIC torque limiting"
    checks:
      max_contact_force_peak_n: 30.0        # below the crushing force
      max_contact_broken: 0
      max_tau_a_bound_excess_max: 0.5       # N m beyond the tau_a bounds (one-step prediction error)
      max_phi_bound_excess_max: 1.0e-6
arm_controller:
  ros__parameters:
    mode: torque_limit
