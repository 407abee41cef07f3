# What the hover scenarios under wind and a mass error share: hover at 1 m, a constant wind of 0.3 N along x and
# 0.2 N along y, and a 20 % mass error (a 0.136 kg payload the controller does not know).
scenario_runner:
  ros__parameters:
    base: multirotor_base.yaml
    abstract: true
multirotor_plant:
  ros__parameters:
    disturbance:
      wind_force: [0.3, 0.2, 0.0]
      payload_mass: 0.136             # 20 % of the nominal 0.68 kg
