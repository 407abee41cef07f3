# arm_free_cnric free-running at wall-clock rate, as on hardware: the plant steps on its 2 kHz timer and
# applies the newest command (no waiting for an answer), stamps are the wall clock, the controller acts on
# the newest state (queue depth 1). A late answer is applied late (the checks' command latency says how
# late); the physics checks are the lockstep run's with wider margins, since a late or missed command
# changes the robot's motion here.
scenario_runner:
  ros__parameters:
    base: arm_free_cnric.yaml
    description: "UR5-class arm, free motion, C-NRIC, plant free-running on its 2 kHz wall-clock timer (processes); fails its physics checks here (README: real-time loops)"
    duration_s: 12.0
    checks:
      min_sim_duration_reached: null      # no simulated duration: the run lasts duration_s of wall clock
      max_replay_max_abs_diff: null       # replay: see the README (the re-run needs every state the controller used)
      max_applied_unmatched_fraction: null
arm_plant:
  ros__parameters:
    clock: wall
    lockstep: false
    max_step_s: 0.05                 # integrate the real interval since the last tick (the base's one period, right
                                     # for lockstep, dropped time at every late tick: the robot lagged its reference)
    sim_duration_s: 0.0
    cmd_timeout_s: 0.05
arm_controller:
  ros__parameters:
    state_queue_depth: 1
