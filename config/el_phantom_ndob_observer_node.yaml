# PHANToM CTC + NDOB with the NDOB as its own node (el_observer as phantom_observer): the controller acts on
# each state once the observer's estimate of it is in (observer.mode: node). Same plant, gains and checks as
# el_phantom_ndob (its base); the observer runs with a copy of the controller's section (share_sections).
scenario_runner:
  ros__parameters:
    base: el_phantom_ndob.yaml
    description: "PHANToM Omni joints 1+3, CTC + NDOB, the NDOB as its own node"
    nodes: [phantom_controller, phantom_observer, phantom_plant]   # stopped in this order too
    share_sections: {phantom_observer: phantom_controller}
    record_topics: [/phantom/joint_states, /phantom/sim_truth, /phantom/joint_commands,
                    /phantom/controller/state, /phantom/observer/estimate, /diagnostics, /rosout]
    compare:
      vs_nodob_joint1: {baseline: el_phantom_nodob, metric: tracking_rms_joint1, min_ratio: 27.0}    # as el_phantom_ndob
      vs_nodob_joint3: {baseline: el_phantom_nodob, metric: tracking_rms_joint3, min_ratio: 440.0}
phantom_controller:
  ros__parameters:
    observer: {type: ndob, mode: node}
phantom_observer:
  ros__parameters:
    observer: {mode: embedded}            # the observer itself (its copy of the controller's section)
