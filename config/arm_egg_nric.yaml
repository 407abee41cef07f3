scenario_runner:
  ros__parameters:
    base: arm_egg_base.yaml
    description: "UR5-class arm, Experiment 2 (egg), plain NRIC"
    checks:
      # deterministic in lockstep (identical in repeated runs); measured at the test length and at 14 s simulated,
      # limits 1.25x the larger value (lower bounds 0.8x the smaller)
      min_contact_broken: 1                 # NRIC pushes through the crushing force (measured peak 30.03 N, 0.19 s in)
      min_tau_a_peak: 14.1                  # N m: measured 17.65 (C-NRIC: 14.8, bounded)
arm_controller:
  ros__parameters:
    mode: nric
