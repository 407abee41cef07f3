# Tracking under parameter uncertainty (multirotor_track_base.yaml): figure-eight 2 m at 0.5 rad/s, linear MPC, observer embedded.
scenario_runner:
  ros__parameters:
    base: multirotor_track_base.yaml
    description: "quadrotor figure-eight 2 m at 0.5 rad/s, linear MPC, observer embedded, 20 % mass and -10 % thrust errors"
    checks:
      max_tracking_rms_m: 0.01   # measured 0.00507 m (one 20 s suite run on this VM), limit 2x
    compare:
      vs_no_observer: {baseline: multirotor_figure_eight_lmpc_nodob, metric: tracking_rms_m, min_ratio: 45.0}   # measured 91x, limit 1/2
mpc_controller:
  ros__parameters:
    controller: {type: linear}
    observer: {mode: embedded}
    reference: {type: figure_eight, position: [0.0, 0.0, 1.0], amplitude: [2.0, 2.0, 0.0], frequency: 0.5}
