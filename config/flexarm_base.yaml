# Flexible two-link manipulator (seed 004): every parameter of every node, with the values we chose. Scenario
# files (flexarm_*.yaml) name this file as `base` and override what differs.
#
# Physical values: the Quanser 2-DOF Serial Flexible Link (2DSFL), Quanser's setup script config_2dsfl.m (2011,
# as mirrored in github.com/basta/quanser-2-dof-serial-flexible-link, software/quanser_original/):
#   M1 = J11 = Kg1^2 Jm1 + J1fix = 100^2 x 6.28e-6 + 7.3616e-4 = 0.0635 kg m^2   ("J11 = Jeqm1 + J1fix")
#   M2 = J21 = Kg2^2 Jm2 + J2fix = 50^2 x 1.03e-6 + 4.4455e-4 = 0.00302 kg m^2   ("J21 = Jeqm2 + J2fix")
#   m1 = J12 - J2fix - J22 = 0.17043 - 0.00044 - 0.0064 = 0.1636 kg m^2 (J12: link 1 "loaded with the second
#        serial link mechanism" about joint 1; ours: stage 2's own rotating parts are M2 and m2 here)
#   m2 = J22 = 0.0064 kg m^2 ("J22 = J22_meas")
#   k1 = Ks1 = 39.96 N m/rad, k2 = Ks2 = 6.86 N m/rad (beam formula; the file's old impulse tests: 27.0 / 2.5)
#   c1 = 0 (B12 "neglected"), c2 = B22 = 0.0856 N m s/rad ("from torque impulse test")
#   joint friction 0 (ours: B11 4.0 / B21 1.5 were fitted to the voltage-driven step and hold the back-EMF)
#   deflection limit 2 deg (DTHETA_MAX: the file's T_MAX = Ks x 2 deg = 1.39 / 0.24 N m)
# Modes (test_flexible_arm_model.py): 4.70 Hz and 9.20 Hz (zeta 0.36) with the hubs free. The seed's 0.1 s
# sampling has its Nyquist frequency at 5 Hz, below the second mode: we sample at 0.02 s (25 Hz Nyquist, 5.4
# samples per period of the fastest mode), and run the seed's 0.1 s as its own scenarios (README: both ways).
scenario_runner:
  ros__parameters:
    system: flexible_arm
    abstract: true
    duration_s: 60.0                  # wall-clock cap; the run ends when the plant reached sim_duration_s
    failure_grace_s: 2.0
    nodes: [flexible_arm_controller, flexible_arm_plant]   # the plant starts stepping once the controller reads
    record_topics: [/flex/joint_states, /flex/state, /flex/command, /flex/observer/estimate, /flex/observer/status,
                    /flex/controller/status, /diagnostics, /rosout]
    share_sections: {flexible_arm_observer: flexible_arm_controller}
    checks:
      settle_band: 0.01               # the seed's 99 %
      steady_window_s: 1.0            # steady offset: mean error over the run's last 1 s
      window_start_s: 3.0             # ringing: after the step has settled
      d_band: 0.1                     # load estimate converged: within 10 % of |d|
      max_dropped_messages: 0
      max_node_failures: 0
      min_sim_duration_reached: 1
      min_settled: 1
      max_applied_mismatch: 0         # lockstep: every period applied the answer to the sample that opened it
      max_input_rejections: 0
      max_torque_excess: 1.0e-9
      # the controller re-run on the bag through its loop object (deterministic: 0.0)
      max_controller_replay_max_abs_diff: 1.0e-12
    timing_checks:                    # wall clock: reported, not part of the verdict
      max_solve_time_p99_s: 0.02      # within the period

flexible_arm_plant:
  ros__parameters:
    control_period: 0.02
    substep_s: 0.001                  # exact ZOH in 1 ms steps: the intersample motion is in /flex/state only at
                                      # the samples; the plots of the seed are at the samples too
    arm:
      hub_inertia: [0.0635, 0.00302]
      link_inertia: [0.1636, 0.0064]
      stiffness: [39.96, 6.86]
      link_damping: [0.0, 0.0856]
      joint_friction: [0.0, 0.0]
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    torque_limit: [100.0, 100.0]
    noise:
      snr_db: 0.0
      signal_amplitude: 1.0471975511965976   # pi/3, the step
      seed: 4
    load:
      deflection: [0.0, 0.0]
      start_s: 0.0
    fault:
      nan_samples: [-1]
    sim_duration_s: 6.0
    cmd_timeout_s: 2.0
    activation_subscribers: 3         # the recorder on both topics + the controller on /flex/state (or the
                                      # observer on /flex/joint_states)

flexible_arm_controller:
  ros__parameters:
    controller:
      type: state_mpc
    control_period: 0.02
    model:                            # nominal = the plant's (the seed's design model)
      hub_inertia: [0.0635, 0.00302]
      link_inertia: [0.1636, 0.0064]
      stiffness: [39.96, 6.86]
      link_damping: [0.0, 0.0856]
      joint_friction: [0.0, 0.0]
    mpc:
      horizon: 20                     # 0.4 s; the step is feasible from N = 10 on (README)
      q: [20.0, 50.0, 500.0, 40.0, 20.0, 50.0, 500.0, 40.0]   # the seed's Q
      r: [0.01, 0.01]                 # ours: the seed's R = 0 leaves the DARE ill-posed
      terminal_extra_steps: 2
      max_iter: 500
      eps_abs: 1.0e-7
    constraints:
      deflection_max: 0.03490658503988659    # 2 deg (Quanser)
      joint_angle_max: 3.141592653589793     # the seed's pi
      joint_rate_max: [6.283185307179586, 6.283185307179586]   # the seed's 2 pi
      workspace_bound: 2.6179938779914944    # 5 pi/6 (ours: the seed's pi/2 excludes its own reference 2 pi/3)
      torque_max: [100.0, 100.0]             # the seed's 100
    reference:
      joint_angles: [1.0471975511965976, 1.0471975511965976]   # the seed's pi/3, pi/3
    target:
      q_s: 10000.0
      r_s: 1.0e-6
    observer:
      disturbance_model: load
      gain: kalman
      q_x: [1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8, 1.0e-8]
      q_d: [1.0e-6, 1.0e-6]
      r: [1.1e-8, 1.1e-8]
      pole_radius: 0.8
