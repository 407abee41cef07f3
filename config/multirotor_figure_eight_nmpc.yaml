# Tracking under parameter uncertainty (multirotor_track_base.yaml): figure-eight 2 m at 0.5 rad/s, nonlinear MPC, observer embedded.
scenario_runner:
  ros__parameters:
    base: multirotor_track_base.yaml
    description: "quadrotor figure-eight 2 m at 0.5 rad/s, nonlinear MPC, observer embedded, 20 % mass and -10 % thrust errors"
    checks:
      max_tracking_rms_m: 0.0034   # measured 0.00172 m (one 20 s suite run on this VM), limit 2x
    compare:
      vs_no_observer: {baseline: multirotor_figure_eight_nmpc_nodob, metric: tracking_rms_m, min_ratio: 40.0}   # measured 80x, limit 1/2
mpc_controller:
  ros__parameters:
    controller: {type: nonlinear}
    observer: {mode: embedded}
    reference: {type: figure_eight, position: [0.0, 0.0, 1.0], amplitude: [2.0, 2.0, 0.0], frequency: 0.5}
