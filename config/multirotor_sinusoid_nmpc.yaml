# Tracking under parameter uncertainty (multirotor_track_base.yaml): sinusoid 1 m at 0.5 rad/s, nonlinear MPC, observer embedded.
scenario_runner:
  ros__parameters:
    base: multirotor_track_base.yaml
    description: "quadrotor sinusoid 1 m at 0.5 rad/s, nonlinear MPC, observer embedded, 20 % mass and -10 % thrust errors"
mpc_controller:
  ros__parameters:
    controller: {type: nonlinear}
    observer: {mode: embedded}
    reference: {type: sinusoid, position: [0.0, 0.0, 1.0], amplitude: [1.0, 1.0, 0.0], frequency: 0.5}
