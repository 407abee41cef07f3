# Experiment 1 (wall) of seed 001, shared by the NRIC and C-NRIC scenarios: the obstacle and the reference.
scenario_runner:
  ros__parameters:
    base: arm_base.yaml
    abstract: true
arm_plant:
  ros__parameters:
    initial_position: [-0.4, -1.6, 1.7, -1.57, -1.47, 0.0]   # = q_d(0)
    contact:
      enabled: true
      name: wall
      frame: tool0
      offset: [0.0, 0.0, 0.05]       # a 5 cm finger on the flange
      plane_point: [0.0, -0.18, 0.0] # wall y = -0.18 m (reached at q1 ~ 0.15 rad); the sweep's end (0.2 rad) is
      plane_normal: [0.0, 1.0, 0.0]  # 2.7 cm behind the surface
      stiffness: 20000.0             # N/m: a padded rigid obstacle
      damping: 100.0
arm_controller:
  ros__parameters:
    reference:                       # joint 1 sweeps -0.4 -> 0.2 -> -0.4 rad (8 s period); joints 3 and 5 move
      offsets: [-0.1, -1.6, 1.6, -1.57, -1.57, 0.0]
      amplitudes: [-0.3, 0.0, 0.1, 0.0, 0.1, 0.0]
      frequencies: [0.785, 0.0, 1.3, 0.0, 1.3, 0.0]
      phases: [1.5707963267948966]
