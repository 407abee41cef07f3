# NDOB 4-channel teleoperation with the NDOBs (69)-(70) on both sides
scenario_runner:
  ros__parameters:
    base: teleop_base.yaml
    description: "4-channel teleoperation, NDOBs on master and slave (Figs. 14-18, with DOB)"
    checks:
      # Deterministic in lockstep (identical in repeated runs); measured at 12 s and 30 s of simulated time, limits
      # 1.25x the larger value.
      max_position_error_rms_settled: 1.3e-4     # m after 8 s: measured 9.2e-5 (30 s) - 1.04e-4 (12 s)
      # |J^T (f_hat - f_d)| in N m (a joint torque: finite also near the singularity q2 = 0)
      max_estimation_error_rms_master: 0.28      # measured 0.136 (30 s) - 0.223 (12 s)
      max_estimation_error_rms_slave: 0.28       # measured 0.139 - 0.222
      max_estimation_error_max_master: 2.6       # measured 2.03 (the start-up transient)
      max_estimation_error_max_slave: 2.2        # measured 1.74
      max_force_error_rms: 1.03                  # N, f_h - f_e (transparency): measured 0.49 (30 s) - 0.82 (12 s)
    compare:
      # issue: >= 10x smaller RMS master-slave position error after the first 2 s, in the seed's 30 s simulation
      # (measured 11.x; the slow error pole makes it smaller in shorter runs: 7.3x at 12 s)
      vs_no_dob: {baseline: teleop_nodob, metric: position_error_rms, min_ratio: 10.0}
      # after the slow error pole's transient (see teleop_base.yaml): measured 1279x at 12 s, limit 1/1.25
      vs_no_dob_settled: {baseline: teleop_nodob, metric: position_error_rms_settled, min_ratio: 1000.0}
