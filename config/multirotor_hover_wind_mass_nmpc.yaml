# As multirotor_hover_wind_mass with the nonlinear MPC (CasADi multiple shooting, Gauss-Newton real-time
# iteration condensed onto ProxSuite, N = 20 at 0.1 s, the ACADO listing's bounds) and the embedded observer.
scenario_runner:
  ros__parameters:
    base: multirotor_hover_wind_mass.yaml
    description: "quadrotor hover, wind + 20 % mass error, nonlinear MPC (RTI) + disturbance observer"
mpc_controller:
  ros__parameters:
    controller: {type: nonlinear}
