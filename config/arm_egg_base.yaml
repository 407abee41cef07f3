# Experiment 2 (egg) of seed 001, shared by the NRIC and C-NRIC scenarios: the obstacle and the reference.
scenario_runner:
  ros__parameters:
    base: arm_base.yaml
    abstract: true
arm_plant:
  ros__parameters:
    initial_position: [0.0, -1.6, 1.6, -1.57, -1.57, 0.0]   # = q_d(0): the top of the stroke
    contact:
      enabled: true
      name: egg
      frame: tool0
      offset: [0.0, 0.0, 0.05]
      plane_point: [0.0, 0.0, 0.23]  # egg top at z = 0.23 m; the stroke's bottom is z = 0.178 m (5.2 cm lower)
      plane_normal: [0.0, 0.0, 1.0]
      stiffness: 2900.0              # N/m: the finger's soft pad (~3 N/mm) in series with the shell (~100 N/mm);
      damping: 20.0                  # a bare steel finger on a shell crushes it on impact, whatever the controller
      break_force: 30.0              # N: a chicken egg cracks at ~27-45 N under compression (README)
arm_controller:
  ros__parameters:
    reference:                       # q_d = Q_top + d(t) [0, 1.5, 1, -2.5, 0, 0], d = 0.1 (1 - cos w t): the finger
      offsets: [0.0, -1.45, 1.7, -1.82, -1.57, 0.0]   # moves down 20 cm and back in 6 s, tool vertical
      amplitudes: [0.0, -0.15, -0.1, 0.25, 0.0, 0.0]
      frequencies: [1.0471975511965976]
      phases: [1.5707963267948966]
