scenario_runner:
  ros__parameters:
    base: arm_wall_base.yaml
    description: "UR5-class arm, Experiment 1 (wall), plain NRIC"
    checks:                          # what the paper reports for NRIC: blocked, e_nr and tau_a grow
      min_contact_force_peak_n: 100.0       # (measured offline 157 N; C-NRIC 45 N)
      min_tau_a_peak: 40.0                  # N m (measured offline 69 N m; C-NRIC 21 N m)
arm_controller:
  ros__parameters:
    mode: nric
