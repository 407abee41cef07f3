# arm_free_cnric with the controller and the plant composed in one process (nodes/container.py), on one
# EventsExecutor: the state/command round trip stays inside the process (DESIGN.md: ~100 us p50 against
# ~280 us across processes). Same physics and checks as arm_free_cnric; the timing is what differs.
scenario_runner:
  ros__parameters:
    base: arm_free_cnric.yaml
    description: "UR5-class arm, free motion, C-NRIC e_nr bounds, controller and plant composed in one process"
    composed: [arm_controller, arm_plant]
    timing_checks:
      # measured on an idle host (two runs, 6 s simulated): 1043-1109 Hz, 65-73 % on time, period p99 1.5-1.7 ms
      # (processes: 2.2-2.5 ms), latency p99 1850-1940 us (processes: 3150-3720). Floors 0.8x / 1.3x of those.
      min_control_rate_hz: 850.0
      min_control_on_time_fraction: 0.5
      max_control_period_p99_s: 0.0022
      max_plant_cmd_latency_p99_us: 2500.0
