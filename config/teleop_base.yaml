# NDOB 4-channel bilateral teleoperation (seed 003, eqs. 51-74, "NDOB-based 4-channel teleoperation
# simulations", Figs. 13-18): planar two-link master and slave, each robot and each controller its own
# node, plus the operator/environment node. Every value from the seed's simulation section is here;
# the few we had to choose are marked "ours".
scenario_runner:
  ros__parameters:
    system: teleop
    recorder_executor: events
    duration_s: 180.0                 # wall-clock cap; the run ends when both plants reached sim_duration_s (30 s
                                      # simulated: the slow error pole, -1.02 rad/s with K_v = K_p = 50, needs ~5 s to
                                      # settle from the seed's initial offset; 30 s shows the steady behaviour).
                                      # In lockstep this machine simulates ~0.45 s per second (README)
    failure_grace_s: 2.0
    # plants (braked until their controller's first command) and the operator first, controllers last
    nodes: [master_plant, slave_plant, operator_environment, slave_controller, master_controller]
    stop_order: reverse             # controllers stop first
    start_gaps_s: [1.5, 1.5, 1.5, 1.5, 0.0]   # after each node: the recorder subscribes before the next
                                      # starts. The slave controller 1.5 s before the master's: started together,
                                      # the master could answer its start state (and its plant move on) before the
                                      # slave's subscriptions had matched the master plant's held start state, which
                                      # the slave then waited for until the master plant's 2 s time-out (a fresh-clone
                                      # run: one stale command, and the node-mode run no longer matched). Scenario
                                      # time 0 is still when both step their start state (lockstep)
    record_topics: [/master/joint_states, /master/sim_truth, /master/sensed_wrench, /master/joint_commands,
                    /master/channel, /master/controller/estimate, /master/external_wrench,
                    /slave/joint_states, /slave/sim_truth, /slave/sensed_wrench, /slave/joint_commands,
                    /slave/channel, /slave/controller/estimate, /slave/external_wrench,
                    /operator/hand_target, /diagnostics, /rosout]
    checks:
      window_start_s: 2.0             # issue: "after the first 2 s"
      settled_start_s: 8.0            # ours: also reported after the transient of the slow pole
      max_dropped_messages: 0
      max_node_failures: 0
      min_sim_duration_reached: 1           # both plants simulated sim_duration_s (not cut short by the wall-clock cap)
      max_input_rejections_master: 0
      max_input_rejections_slave: 0
      max_operator_stale_updates: 0         # the operator node never sent zero force for a stale state
      max_plant_command_rejections_master: 0   # lockstep: every step had its controller's answer (no time-out)
      max_plant_command_rejections_slave: 0
      max_plant_wrench_timeouts_master: 0      # ... and the operator's wrench
      max_plant_wrench_timeouts_slave: 0
      # each controller re-run on the bag through its loop object (teleop_replay.py): command, estimate and channel
      # as recorded (measured 0.0: deterministic, the same code on the same numbers)
      max_controller_replay_max_abs_diff_master: 1.0e-9
      max_controller_replay_max_abs_diff_slave: 1.0e-9
    timing_checks:                          # wall clock: reported, not part of the verdict (evaluation/checks.py)
      min_control_rate_hz_master: 100.0     # 250 Hz of simulated time; in lockstep this VM steps at 110-120 Hz
      min_control_rate_hz_slave: 100.0

master_plant:
  ros__parameters:
    topic_prefix: /master
    model:
      type: two_link
      link_masses: [2.3, 2.3]         # seed: true m_1m = m_2m = 2.3 kg
      link_lengths: [0.5, 0.5]        # seed: l_1m = l_2m = 0.5 m
    step_period: 0.004                # ours: 250 Hz (README: 14 messages per tick over 7 processes, 2 cores)
    clock: sim                        # ours: both robots in lockstep with their controllers on one simulated time
    lockstep: true                    # base (sim_start_s): a step waits for its controller's command and the operator's
    sim_start_s: 1000.0               # wrench answering the state before the last (one period of delay, fixed); run on
    lockstep_pacing: free             # (ours) a step as soon as its answers are in: faster than timer pacing
                                      # the wall clock, this VM's stalls made 1 run in 2 diverge (README)
    integration_substeps: 2           # RK4 at 2 ms: friction slope F_s/v_eps = 175 N m s/rad over >= 0.5 kg m^2
    initial_position: [0.5235987755982988, 0.7853981633974483]    # seed: q_0m = [30, 45] deg, at rest
    initial_velocity: [0.0, 0.0]
    cmd_timeout_s: 5.0                # lockstep: wait this long for an answer (simulated time stands still meanwhile),
                                      # then step on with the safe torque; this VM stalls every process 10-250 ms.
                                      # 5 s, not 2: the slave side starts 1.5 s before the master controller, and
                                      # once the slave plant's first step waited 2.0 s for the master's first channel
                                      # (master ready 2.3 s after the slave's first command: one stale command, a
                                      # fresh-clone run). Waiting is harmless here: the simulated robot stands still.
    sim_duration_s: 30.0              # see scenario_runner.duration_s
    torque_limit: [300.0]             # ours: actuator limit (the start-up transient peaks ~150 N m); bounds the
                                      # law near the Jacobian singularity q2 = 0, which the seed assumes away
    safe_damping: [5.0]
    payload:                          # the operator's hand: seed m_h = 11.6 kg, integrated with the handle
      mass: 11.6
      gravity: false
      beyond_sensor: true
    friction:                         # seed: F_c = 0.49, F_s = 3.5, F_v = 0.15, v_s = 0.189 (its ref. [69])
      coulomb: [0.49]
      static: [3.5]
      viscous: [0.15]
      stribeck_velocity: [0.189]
      sign_velocity: 0.02             # ours: smoothing of sgn(q') (2 % of the seed's v_s = 0.189... 10 %)
    external_wrench:
      enabled: true
      timeout_s: 0.25

slave_plant:
  ros__parameters:
    topic_prefix: /slave
    model:
      type: two_link
      link_masses: [1.5, 1.5]         # seed: true m_1s = m_2s = 1.5 kg
      link_lengths: [0.5, 0.5]
    step_period: 0.004
    clock: sim                        # as the master (see there)
    lockstep: true
    sim_start_s: 1000.0
    lockstep_pacing: free
    integration_substeps: 2
    initial_position: [0.0, 0.39269908169872414]                  # seed: q_0s = [0, 22.5] deg
    initial_velocity: [0.0, 0.0]
    cmd_timeout_s: 5.0                # as the master
    sim_duration_s: 30.0
    torque_limit: [300.0]
    safe_damping: [5.0]
    payload:                          # seed: 0.5 kg payload on the slave's end effector
      mass: 0.5
      gravity: true
      beyond_sensor: false
    friction:
      coulomb: [0.49]
      static: [3.5]
      viscous: [0.15]
      stribeck_velocity: [0.189]
      sign_velocity: 0.02
    disturbance:                      # seed: tau_d = sin(4 pi t) on the slave's joint 2
      amplitudes: [0.0, 1.0]
      frequencies: [0.0, 12.566370614359172]
      phases: [0.0, 0.0]
    external_wrench:
      enabled: true
      timeout_s: 0.25

master_controller:
  ros__parameters:
    role: master
    topic_prefix: /master
    other_prefix: /slave
    model:                            # seed: nominal m^_1m = 2.82, m^_2m = 2.36, l^_1m = 0.62, l^_2m = 0.56
      type: two_link
      link_masses: [2.82, 2.36]
      link_lengths: [0.62, 0.56]
      kinematic_link_lengths: [0.5, 0.5]   # ours: calibrated kinematics, +/-25 % only in the dynamics
    control_period: 0.004
    trigger: state                    # one step per state sample, with the slave's channel of the sample before
    gains:
      k_v: [50.0]                     # seed: K_mv = 50 I
      k_p: [50.0]                     # seed: K_mp = 50 I
      c_mf: [1.0]                     # seed: C_mf = C_sf = I
      c_sf: [1.0]
      gamma: 1.0                      # seed
    observer:
      enabled: true
      gain: [50.0]                    # seed: L_m = 50 I, f_d_hat(0) = 0
      bound: [500.0]                  # ours: N, 5x the largest disturbance seen
    signal_filter_hz: 2.0             # ours: see controllers/teleop.py (250 Hz, stable with 1-3 periods of delay)
    use_acceleration_channel: true
    force_limit: [600.0]              # ours: N, Cartesian control force
    torque_limit: [300.0]             # = the plant's actuator limit
    safe_damping: [5.0]
    state_timeout_s: 2.0             # trigger: state: report no complete input for this long (the plant waits as long)

slave_controller:
  ros__parameters:
    role: slave
    topic_prefix: /slave
    other_prefix: /master
    model:                            # seed: nominal m^_1s = 1.16, m^_2s = 1.29, l^_1s = 0.38, l^_2s = 0.52
      type: two_link
      link_masses: [1.16, 1.29]
      link_lengths: [0.38, 0.52]
      kinematic_link_lengths: [0.5, 0.5]
    control_period: 0.004
    trigger: state                    # one step per state sample, with the master's channel of the sample before
    gains:
      k_v: [50.0]                     # seed: K_sv = 50 I
      k_p: [50.0]                     # seed: K_sp = 50 I
      c_mf: [1.0]
      c_sf: [1.0]
      gamma: 1.0
    observer:
      enabled: true
      gain: [50.0]                    # seed: L_s = 50 I
      bound: [500.0]
    signal_filter_hz: 2.0
    use_acceleration_channel: true
    force_limit: [600.0]              # ours: N, Cartesian control force
    torque_limit: [300.0]             # = the plant's actuator limit
    safe_damping: [5.0]
    state_timeout_s: 2.0             # as the master

operator_environment:
  ros__parameters:
    period: 0.004
    trigger: state                    # answer each robot state (the lockstep plants wait for the wrench)
    state_timeout_s: 0.25
    master_link_lengths: [0.5, 0.5]
    slave_link_lengths: [0.5, 0.5]
    hand: {mass: 11.6, damping: 17.0, stiffness: 243.0}            # seed (its ref. [66])
    environment: {damping: 5.0, stiffness: 1.0, force: [0.0, 0.0]}  # seed: b_e = 5, k_e = 1, f_e* = 0
    motion:                           # seed: master joint 2 from 45 to 81.5 deg, joint 1 fixed (at 30 deg)
      joint1_deg: 30.0
      joint2_start_deg: 45.0
      joint2_end_deg: 81.5
      start_s: 2.0                    # ours: when and how fast (the seed does not say)
      end_s: 6.0
