# no DOB, N = 80, band-limited Gaussian noise (Extension 3 baseline)
scenario_runner:
  ros__parameters:
    base: wmr_base.yaml
    description: "no DOB, N = 80, band-limited Gaussian noise (Extension 3 baseline)"
    checks:
      max_tracking_rms_m: 0.039           # the baseline: measured 0.022-0.026 (6 runs), limit 1.5x the largest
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
    observer: {type: none}
