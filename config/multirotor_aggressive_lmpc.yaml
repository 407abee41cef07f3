# The aggressive reference where the nonlinear MPC should beat the linear one: a figure-eight of 2 m at 1.0 rad/s
# asks for 4.25 m/s^2 at its peak (23.4 deg of tilt, beyond the linear MPC's 20 deg bound and its small-angle model), under the
# parameter uncertainty of multirotor_track_base.yaml, with the observer; linear MPC.
scenario_runner:
  ros__parameters:
    base: multirotor_track_base.yaml
    description: "quadrotor aggressive figure-eight (2 m, 1.0 rad/s), linear MPC + observer"
    checks:
      max_tracking_rms_m: 0.14   # measured 0.0683 m (one 20 s suite run on this VM), limit 2x
mpc_controller:
  ros__parameters:
    controller: {type: linear}
    reference: {type: figure_eight, position: [0.0, 0.0, 1.0], amplitude: [2.0, 2.0, 0.0], frequency: 1.0}
