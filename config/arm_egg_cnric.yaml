# Experiment 2 (seed 001 Sec. V-B): C-NRIC with torque limiting (23)-(27), the paper's bounds.
scenario_runner:
  ros__parameters:
    base: arm_egg_base.yaml
    description: "UR5-class arm, Experiment 2 (egg), C-NRIC torque limiting"
    checks:
      max_contact_force_peak_n: 30.0        # below the crushing force
      max_contact_broken: 0
      # N m beyond the tau_a bounds: the QP bounds the one-step prediction (19)-(20), which misses ~K dt q_r''
      # (q_r'' is not measured): 0.27-0.41 N m measured in contact, against the 18 / 8 / 2 N m bounds
      max_tau_a_bound_excess_max: 1.0
      max_phi_bound_excess_max: 1.0e-6
arm_controller:
  ros__parameters:
    mode: torque_limit
