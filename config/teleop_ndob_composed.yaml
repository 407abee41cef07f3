# teleop_ndob with its five nodes (two plants, the operator/environment, two controllers) in one process on
# one executor (nodes/container.py): 14 messages per tick stay inside the process. Same lockstep physics and
# checks as teleop_ndob; the wall-clock rate is what differs (README: real-time loops).
scenario_runner:
  ros__parameters:
    base: teleop_ndob.yaml
    description: "NDOB 4-channel teleoperation, all five nodes composed in one process"
    composed: [master_plant, slave_plant, operator_environment, slave_controller, master_controller]
