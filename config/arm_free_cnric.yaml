# Free motion (seed 001 Fig. 5, free-motion parts): every joint moving, no obstacle; C-NRIC with the e_nr
# bounds of Experiment 1 must track within 1e-3 rad RMS per joint with the QP inactive (mu* = 0).
scenario_runner:
  ros__parameters:
    base: arm_base.yaml
    description: "UR5-class arm, free motion, C-NRIC e_nr bounds (QP inactive)"
    checks:
      max_tracking_rms_worst_joint: 1.0e-3   # rad, after the transient (issue acceptance)
      max_gtmu_max_abs: 1.0e-6               # N m: mu* = 0 throughout
      max_e_nr_bound_excess_max: 0.0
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
