# el_phantom_ndob_wallclock with the controller and the plant in one process (nodes/container.py).
scenario_runner:
  ros__parameters:
    base: el_phantom_ndob_wallclock.yaml
    description: "PHANToM Omni joints 1+3, CTC + NDOB, free-running 1 kHz, controller and plant composed"
    composed: [phantom_controller, phantom_plant]
