# DOB2, N = 80, band-limited Gaussian noise (Extension 3: wrong model, reported)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB2, N = 80, band-limited Gaussian noise (Extension 3: wrong model, reported)"
wmr_plant:
  ros__parameters:
    disturbance:
      harmonic_amplitudes: [0.0, 0.0]
      noise_std: 0.1
      noise_bandwidth_hz: 0.5
      noise_bound: 0.3
      noise_seed: 7
drmpc_controller:
  ros__parameters:
    observer: {type: dob2}
