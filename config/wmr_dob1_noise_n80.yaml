# DOB1, N = 80, band-limited Gaussian noise (Extension 3)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "DOB1, N = 80, band-limited Gaussian noise (Extension 3)"
    checks:
      max_tracking_rms_m: 0.016           # measured 0.0082-0.0105 (5 runs), limit 1.5x the largest
      max_estimation_rms_ratio: 0.11      # measured 0.073-0.074, limit 1.5x
    compare:
      baseline: wmr_nodob_noise_n80
      min_tracking_improvement: 1.45      # measured 2.2-2.9x (issue: DOB1 helps under noise), 1/1.5 of the lowest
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
    observer: {type: dob1}
