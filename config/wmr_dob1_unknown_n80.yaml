# DOB1, N = 80, unknown bounded disturbance (smooth square wave)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 80, unknown bounded disturbance (smooth square wave)"
wmr_plant:
  ros__parameters:
    disturbance:
      harmonic_amplitudes: [0.0, 0.0]
      unknown_amplitude: 0.15
      unknown_period: 7.0
drmpc_controller:
  ros__parameters:
    observer: {type: dob1}
