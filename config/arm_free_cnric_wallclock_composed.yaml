# arm_free_cnric_wallclock with the controller and the plant in one process (nodes/container.py).
scenario_runner:
  ros__parameters:
    base: arm_free_cnric_wallclock.yaml
    description: "UR5-class arm, free motion, C-NRIC, free-running 2 kHz, controller and plant composed; fails its physics checks here (README: real-time loops)"
    composed: [arm_controller, arm_plant]
