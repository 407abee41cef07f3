# As flexarm_step_state_mpc with the torque bounds of the hardware (Quanser 2DSFL: the allowable torques
# T_MAX = Ks x 2 deg = 1.39 and 0.24 N m of config_2dsfl.m) in the controller and the plant's actuators.
scenario_runner:
  ros__parameters:
    base: flexarm_step_state_mpc.yaml
    description: "flexible arm, step to pi/3, state MPC with the hardware's torque bounds"
    checks:
      max_settling_steps: 98          # measured 78 (torque 1.39 / 0.24 N m: the deflection bound binds first)
flexible_arm_plant:
  ros__parameters:
    torque_limit: [1.39, 0.24]
flexible_arm_controller:
  ros__parameters:
    constraints: {torque_max: [1.39, 0.24]}
