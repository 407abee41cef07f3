# wmr_dob2_harmonic_n80 with the real-time iteration (issue 13): one Gauss-Newton QP per tick, solved by HPIPM
# (controllers/drmpc.py, solver rti_hpipm+ipopt; IPOPT for the cold start and when a QP fails). Its tracking is the
# full SQP's (benchmarks/bench_drmpc.py --solver rti_hpipm+ipopt --reference sqp_qrqp+ipopt: RMS 3.423e-4 m both).
scenario_runner:
  ros__parameters:
    base: wmr_dob2_harmonic_n80.yaml
    description: "DOB2, N = 80, harmonic disturbance, DRMPC by real-time iteration (HPIPM)"
    compare:                              # (a comparison is not inherited from the base file)
      baseline: wmr_nodob_harmonic_n80
      min_tracking_improvement: 6.2       # as wmr_dob2_harmonic_n80 (its loaded-run margin); measured 14-46x (5 idle
                                          # runs: 1.1-3.7 mm against the baseline's 51 mm)
drmpc_controller:
  ros__parameters:
    solver: {name: rti_hpipm+ipopt}
