# DOB1, N = 80, unknown bounded disturbance (smooth square wave)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 80, unknown bounded disturbance (smooth square wave)"
    checks:
      max_tracking_rms_m: 0.011           # measured 0.0050-0.0074 (5 runs), limit 1.5x the largest
      max_estimation_rms_ratio: 0.125     # measured 0.078-0.083, limit 1.5x
wmr_plant:
  ros__parameters:
    disturbance:
      harmonic_amplitudes: [0.0, 0.0]
      unknown_amplitude: 0.15
      unknown_period: 7.0
drmpc_controller:
  ros__parameters:
    observer: {type: dob1}
