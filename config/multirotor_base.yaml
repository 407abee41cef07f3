# Multirotor position MPC (seed 002): every parameter of every node, with the values we chose. Scenario files
# (multirotor_*.yaml) name this file as `base` and override what differs. Vehicle: rotors_simulator's AscTec
# Hummingbird (published: mass 0.68 kg, arm 0.17 m, J = diag(0.007, 0.007, 0.012), k_n 8.54858e-6, k_m 0.016,
# n_max 838 rad/s); MPC weights: mav_control_rw's published linear-MPC set; the roll/pitch model identified from
# this plant (test_multirotor_models.py: tau 0.217 s, k 1.02).
scenario_runner:
  ros__parameters:
    system: multirotor
    abstract: true
    duration_s: 15.0
    failure_grace_s: 2.0
    nodes: [mpc_controller, multirotor_plant]     # the controller waits for odometry; the plant starts flying
    record_topics: [/quad/odometry, /quad/command, /quad/true_disturbance, /quad/controller/status,
                    /quad/controller/plan, /quad/observer/force_estimate, /quad/observer/status, /diagnostics,
                    /rosout]
    checks:
      window_start_s: 5.0             # tracking metrics from 5 s after the first tick (start-up transient: ~3 s)
      steady_window_s: 3.0            # steady offset: the mean error over the run's last 3 s
      max_dropped_messages: 0
      max_node_failures: 0
      max_input_rejection_fraction: 0.01   # ticks on stale odometry (a process stall > state_timeout_s) after the
                                      # first good tick: measured 0-0.14 % (0.4 % with a test run beside it)
    timing_checks:                    # wall clock: reported, not part of the verdict
      max_solve_time_p99_s: 0.008     # = the solve-time budget
      min_control_rate_hz: 90.0       # 100 Hz odometry

multirotor_plant:
  ros__parameters:
    step_period: 0.01                 # 100 Hz odometry (issue: >= 100 Hz)
    integration_substeps: 4           # RK4 and the attitude loop at 400 Hz (a flight controller's attitude rate;
                                      # 1 kHz gives the same response, test_multirotor_models.py, at 2.5x the CPU)
    vehicle:
      mass: 0.68
      arm_length: 0.17
      inertia: [0.007, 0.007, 0.012]
      k_n: 8.54858e-6
      k_m: 0.016
      k_drag: 0.0102                  # ours: 0.1 / g s/m, a drag deceleration of 0.1 1/s x v at hover thrust
      n_max: 838.0
    attitude:
      natural_frequency: [10.0, 10.0, 4.0]   # ours: critically damped, identified as tau 0.217 s
      damping: [1.0, 1.0, 1.0]
    initial_position: [0.0, 0.0, 1.0]
    initial_yaw: 0.0
    disturbance:
      wind_force: [0.0, 0.0, 0.0]
      gust_amplitude: [0.0, 0.0, 0.0]
      gust_frequencies: [0.3, 0.7, 1.3]
      gust_seed: 1
      payload_mass: 0.0
      thrust_coefficient_error: 0.0
    odometry:
      position_noise_std: 0.0
      velocity_noise_std: 0.0
      attitude_noise_std: 0.0
      noise_seed: 2
      delay_steps: 0
    cmd_timeout_s: 0.1
    failsafe_thrust: 0.0              # = the vehicle's weight without payload

mpc_controller:
  ros__parameters:
    controller:
      type: linear
    control_period: 0.01
    model:
      mass: 0.68                      # nominal (the plant's payload is unknown to it)
      roll_tau: 0.22                  # identified (test_multirotor_models.py): 0.217 s
      roll_gain: 1.0                  # identified 1.02 (the fit of a second-order response; final value 1.000)
      pitch_tau: 0.22
      pitch_gain: 1.0
      drag: [0.1, 0.1, 0.0]           # = g k_D of the plant at hover thrust
    mpc:
      dt: 0.1                         # the anchor's prediction step
      horizon: 19                     # the anchor's (CVXGEN T = 18: horizon - 1)
      q_x: [40.0, 40.0, 60.0, 20.0, 20.0, 25.0, 20.0, 20.0]   # mav_control_rw: q_x/y/z, q_vx/vy/vz, q_roll/pitch
      r_u: [35.0, 35.0, 2.0]                                  # r_roll, r_pitch, r_thrust
      r_delta: [0.3, 0.3, 0.0025]                             # r_droll, r_dpitch, r_dthrust
      tilt_max: 0.3490658503988659    # ours: 20 deg (the linearisation holds to 2 %)
      thrust_min: 4.9033              # g / 2 (the seed's ACADO bounds)
      thrust_max: 14.7099             # 1.5 g
    linear:
      formulation: condensed
    nonlinear:
      horizon: 20                     # the ACADO listing's N
      q: [300.0, 300.0, 500.0, 10.0, 10.0, 30.0, 20.0, 20.0]   # mav_control_rw's NMPC: q_x/y/z, q_vx/vy/vz, q_roll/pitch
      r: [50.0, 50.0, 1.0]            # ours: roll_ref, pitch_ref, vertical acceleration
      tilt_max: 0.7853981633974483    # the listing: 45 deg
      mode: rti
      max_iterations: 10
    solve_time_budget_s: 0.008
    state_timeout_s: 0.1              # 10 samples: this VM stalls a process 10-150 ms now and then (README)
    yaw_gain: 1.5
    yaw_rate_max: 1.0
    reference:
      type: hover
      position: [0.0, 0.0, 1.0]
      amplitude: [1.0, 1.0, 0.0]
      frequency: 0.5
      yaw: 0.0
    observer:
      mode: embedded
      q_x: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6]
      q_d: [1.0e-4, 1.0e-4, 1.0e-4]   # ours: the disturbance may drift ~0.01 m/s^2 per 10 ms step (1 sigma)
      r: [1.0e-4, 1.0e-4, 1.0e-4, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-5, 1.0e-5]
      d_bound: 5.0
      max_gap_s: 0.5                  # ours: up to 50 samples predicted across with the applied command; the wind and
                                      # payload persist, and this VM stalls a process up to ~250 ms (0.1 restarted the
                                      # estimate from 0 after one stall: an 11 cm sag at hover)
