# el_phantom_ndob with the controller and the plant in one process (nodes/container.py): the same lockstep
# physics and checks; the timing is what differs (README: real-time loops).
scenario_runner:
  ros__parameters:
    base: el_phantom_ndob.yaml
    description: "PHANToM Omni joints 1+3, CTC + NDOB, controller and plant composed in one process"
    composed: [phantom_controller, phantom_plant]
