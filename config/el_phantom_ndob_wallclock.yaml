# el_phantom_ndob free-running: the plant steps on its 1 kHz wall-clock timer and applies the newest command
# (as the device's servo loop does), the controller acts on the newest state. Wall-clock stamps.
scenario_runner:
  ros__parameters:
    base: el_phantom_ndob.yaml
    description: "PHANToM Omni joints 1+3, CTC + NDOB, plant free-running on its 1 kHz wall-clock timer (processes); fails its physics checks here (README: real-time loops)"
    duration_s: 20.0
    checks:
      min_sim_duration_reached: null      # no simulated duration: the run lasts duration_s of wall clock
      min_applied_delay_one_fraction: null
phantom_plant:
  ros__parameters:
    clock: wall
    lockstep: false
    sim_duration_s: 0.0
    sim_start_s: -1.0
phantom_controller:
  ros__parameters:
    state_queue_depth: 1
