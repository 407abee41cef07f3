# wmr_dob2_harmonic_n80 with the real-time iteration (issue 13): one Gauss-Newton QP per tick, solved by HPIPM
# (controllers/drmpc.py, solver rti_hpipm+ipopt; IPOPT for the cold start and when a QP fails). Its tracking is the
# full SQP's (benchmarks/bench_drmpc.py --solver rti_hpipm+ipopt --reference sqp_qrqp+ipopt: RMS 3.423e-4 m both).
scenario_runner:
  ros__parameters:
    base: wmr_dob2_harmonic_n80.yaml
    description: "DOB2, N = 80, harmonic disturbance, DRMPC by real-time iteration (HPIPM)"
drmpc_controller:
  ros__parameters:
    solver: {name: rti_hpipm+ipopt}
