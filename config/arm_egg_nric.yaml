scenario_runner:
  ros__parameters:
    base: arm_egg_base.yaml
    description: "UR5-class arm, Experiment 2 (egg), plain NRIC"
    checks:
      min_contact_broken: 1                 # NRIC pushes through the crushing force
arm_controller:
  ros__parameters:
    mode: nric
