# DOB2, N = 80, band-limited Gaussian noise (Extension 3: wrong model, reported)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB2, N = 80, band-limited Gaussian noise (Extension 3: wrong model, reported)"
    checks:
      max_tracking_rms_m: 0.011           # measured 0.0055-0.0073 (6 runs), limit 1.5x the largest
      max_estimation_rms_ratio: 0.12      # measured 0.075-0.079 (the wrong internal model: seed "DOB2 crashed"), 1.5x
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
