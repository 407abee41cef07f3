# el_phantom_ndob free-running: the plant steps on its 1 kHz wall-clock timer and applies the newest command
# (as the device's servo loop does), the controller acts on the newest state. Wall-clock stamps.
scenario_runner:
  ros__parameters:
    base: el_phantom_ndob.yaml
    description: "PHANToM Omni joints 1+3, CTC + NDOB, plant free-running on its 1 kHz wall-clock timer (processes); as two processes it fails here when the latency spikes (README: real-time loops)"
    duration_s: 12.0
    checks:
      min_sim_duration_reached: null      # no simulated duration: the run lasts duration_s of wall clock
      min_applied_delay_one_fraction: null     # free-running: the plant applies the newest command, not the answer
      max_applied_unmatched_fraction: null     # to a given state (the command latency reports how late it is)
      # Free-running physics, set from the composed runs (3 runs, idle host, 12 s; limits 1.25x the largest):
      # tracking 1.30-1.32e-4 / 2.39-2.56e-4 rad, estimation 7.2-7.6e-4 / 2.43-2.45e-4 N m (lockstep: 1.19e-4 /
      # 1.67e-4 rad). As two processes the same limits fail when the command latency spikes (p99 4.3-7.6 ms
      # measured): joint 3 then rang in 2 of 3 runs (3.2e-3 and 6.6e-2 rad; 3.1e-4 in the third).
      max_tracking_rms_joint1: 1.65e-4
      max_tracking_rms_joint3: 3.2e-4
      max_estimation_rms_joint1: 9.5e-4
      max_estimation_rms_joint3: 3.1e-4
phantom_plant:
  ros__parameters:
    clock: wall
    lockstep: false
    max_step_s: 0.05                 # integrate the real interval since the last tick (the base's one period, right
                                     # for lockstep, dropped time at every late tick: the robot lagged its reference)
    sim_duration_s: 0.0
    sim_start_s: -1.0
phantom_controller:
  ros__parameters:
    state_queue_depth: 1
