# el_phantom_ndob with the controller and the plant in one process (nodes/container.py): the same lockstep
# physics and checks; the timing is what differs (README: real-time loops).
scenario_runner:
  ros__parameters:
    base: el_phantom_ndob.yaml
    description: "PHANToM Omni joints 1+3, CTC + NDOB, controller and plant composed in one process"
    composed: [phantom_controller, phantom_plant]
    timing_checks:
      # measured (idle host, 8 s simulated): 845 Hz, 99.0 % on time, 8.0 % late, latency p99 1970 us (processes: 866 Hz,
      # 96.8 % on time, 12.4 % late, latency p99 3530 us). Floors 0.9x / 1.3x of those.
      min_control_on_time_fraction: 0.95
      max_control_late_fraction: 0.12
      max_plant_cmd_latency_p99_us: 2600.0
