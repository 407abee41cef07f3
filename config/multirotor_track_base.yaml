# What the tracking scenarios share (the seed's "tracking performance under parameter uncertainty"): the plant is
# 20 % heavier than the controller's model (0.136 kg payload), its rotors give 10 % less thrust than modelled
# (k_n error -0.1) and a 0.2 N wind blows along x; the reference is set per scenario. 20 s runs, metrics from 5 s.
scenario_runner:
  ros__parameters:
    base: multirotor_base.yaml
    abstract: true
    duration_s: 20.0
multirotor_plant:
  ros__parameters:
    disturbance:
      wind_force: [0.2, 0.0, 0.0]
      payload_mass: 0.136
      thrust_coefficient_error: -0.1
