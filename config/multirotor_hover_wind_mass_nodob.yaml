# As multirotor_hover_wind_mass without the observer (d = 0 in the MPC): the wind and the payload leave a steady
# offset (the seed: "disturbance observer is necessary").
scenario_runner:
  ros__parameters:
    base: multirotor_wind_mass_base.yaml
    description: "quadrotor hover, wind + 20 % mass error, linear MPC without observer"
    checks:
      min_steady_offset_m: 0.05       # visibly offset without the observer
mpc_controller:
  ros__parameters:
    observer: {mode: none}
