# arm_free_cnric with the controller and the plant composed in one process (nodes/container.py), on one
# EventsExecutor: the state/command round trip stays inside the process (DESIGN.md: ~100 us p50 against
# ~280 us across processes). Same physics and checks as arm_free_cnric; the timing is what differs.
scenario_runner:
  ros__parameters:
    base: arm_free_cnric.yaml
    description: "UR5-class arm, free motion, C-NRIC e_nr bounds, controller and plant composed in one process"
    composed: [arm_controller, arm_plant]
