# Tracking under parameter uncertainty (multirotor_track_base.yaml): figure-eight 2 m at 0.5 rad/s, nonlinear MPC, observer none.
scenario_runner:
  ros__parameters:
    base: multirotor_track_base.yaml
    description: "quadrotor figure-eight 2 m at 0.5 rad/s, nonlinear MPC, observer none, 20 % mass and -10 % thrust errors"
    checks:
      min_tracking_rms_m: 0.069   # measured 0.138 m (one 20 s suite run): the offset of the mass and thrust
                                       # errors without the observer (z: 0.14-0.46 m), limit 1/2
mpc_controller:
  ros__parameters:
    controller: {type: nonlinear}
    observer: {mode: none}
    reference: {type: figure_eight, position: [0.0, 0.0, 1.0], amplitude: [2.0, 2.0, 0.0], frequency: 0.5}
