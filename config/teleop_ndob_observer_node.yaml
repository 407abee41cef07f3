# NDOB 4-channel teleoperation with each side's NDOB (69)/(70) as its own node (teleop_observer as
# master_observer / slave_observer): each controller steps a sample once its observer's estimate of it is in
# (observer.mode: node). Same plants, gains and checks as teleop_ndob (its base); each observer runs with a
# copy of its controller's section (share_sections), so the commands are those of the embedded NDOB.
scenario_runner:
  ros__parameters:
    base: teleop_ndob.yaml
    description: "4-channel teleoperation, NDOBs on master and slave, each NDOB as its own node"
    nodes: [master_plant, slave_plant, operator_environment, master_observer, slave_observer, master_controller,
            slave_controller]
    checks:
      max_observer_replay_max_abs_diff_master: 1.0e-9   # the observer nodes re-run on the bag (measured 0.0)
      max_observer_replay_max_abs_diff_slave: 1.0e-9
    start_gaps_s: [1.5, 1.5, 1.5, 0.0, 0.0, 0.0, 0.0]   # the observers and the controllers start together
    share_sections: {master_observer: master_controller, slave_observer: slave_controller}
    record_topics: [/master/joint_states, /master/sim_truth, /master/sensed_wrench, /master/joint_commands,
                    /master/channel, /master/controller/estimate, /master/external_wrench,
                    /master/observer/force_estimate,
                    /slave/joint_states, /slave/sim_truth, /slave/sensed_wrench, /slave/joint_commands,
                    /slave/channel, /slave/controller/estimate, /slave/external_wrench,
                    /slave/observer/force_estimate,
                    /operator/hand_target, /diagnostics, /rosout]
master_controller:
  ros__parameters:
    observer: {mode: node}
slave_controller:
  ros__parameters:
    observer: {mode: node}
master_observer:
  ros__parameters:
    observer: {mode: embedded}            # the observer itself (its copy of the controller's section)
slave_observer:
  ros__parameters:
    observer: {mode: embedded}
