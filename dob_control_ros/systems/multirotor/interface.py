"""Topic names and message types of the multirotor scenarios (seed 002). One place the nodes, the recorder, the
offline checks and the re-runs read.

    /quad/odometry           nav_msgs/Odometry        plant, every step_period (100 Hz): pose of base_link in
                                                      world (z up), twist in base_link (REP 105: the child frame),
                                                      as an odometry driver reports; optional noise and delay
    /quad/command            sensor_msgs/JointState   controller -> plant, the RollPitchYawrateThrust command of
                                                      mav_msgs mapped onto a standard message: name = COMMAND_NAMES,
                                                      position = [roll_ref, pitch_ref, yaw_rate_ref, thrust]
                                                      (rad, rad, rad/s, N; roll/pitch ZYX body angles in the yaw
                                                      frame), stamp = the odometry sample it answers. Why this
                                                      message: the only standard one with a header (the stamp pairs
                                                      the answer with its sample), named entries (the plant refuses a
                                                      command whose names differ) and no fixed meaning that our
                                                      fields would contradict (TwistStamped would put angles in a
                                                      velocity); a package message would need rosidl, which the
                                                      PyPI install does not have
    /quad/true_disturbance   geometry_msgs/WrenchStamped  plant: the external force it applied (wind + gusts, world
                                                      frame) and, in torque.z, the mass it flies (payload included):
                                                      what only a simulation knows, for the offline checks
    /quad/observer/force_estimate  geometry_msgs/WrenchStamped  observer node: F_ext_hat = m_nominal d_hat (world
                                                      frame, N), stamp = the odometry sample it estimates at
    /quad/observer/status    diagnostic_msgs/DiagnosticArray  observer node, per estimate: the odometry stamp, the
                                                      stamp of the command it integrated (the re-run uses it), event
    /quad/controller/status  diagnostic_msgs/DiagnosticArray  controller, one per tick: solve time, iterations,
                                                      status, fallback, the reference, the model input u0 and d_hat
                                                      used (STATUS_KEYS)
    /quad/controller/plan    nav_msgs/Path            controller: the predicted positions of the horizon (stamp:
                                                      the sample; pose stamps: sample + k dt)
    /diagnostics             diagnostic_msgs/DiagnosticArray  every node, 1 Hz
"""

ODOMETRY = '/quad/odometry'
COMMAND = '/quad/command'
TRUE_DISTURBANCE = '/quad/true_disturbance'
FORCE_ESTIMATE = '/quad/observer/force_estimate'
OBSERVER_STATUS = '/quad/observer/status'
STATUS = '/quad/controller/status'
PLAN = '/quad/controller/plan'
DIAGNOSTICS = '/diagnostics'

COMMAND_NAMES = ('roll', 'pitch', 'yaw_rate', 'thrust')
WORLD_FRAME = 'world'
BODY_FRAME = 'base_link'

TOPICS = {
    ODOMETRY: 'nav_msgs/msg/Odometry',
    COMMAND: 'sensor_msgs/msg/JointState',
    TRUE_DISTURBANCE: 'geometry_msgs/msg/WrenchStamped',
    FORCE_ESTIMATE: 'geometry_msgs/msg/WrenchStamped',
    OBSERVER_STATUS: 'diagnostic_msgs/msg/DiagnosticArray',
    STATUS: 'diagnostic_msgs/msg/DiagnosticArray',
    PLAN: 'nav_msgs/msg/Path',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}

# Keys of one /quad/controller/status entry (DiagnosticStatus.values; numbers as repr(float)).
STATUS_KEYS = ('odom_stamp_ns', 'input_ok', 'input_error', 'controller', 'solve_time_s', 'iterations', 'status',
               'fallback', 'ref_x', 'ref_y', 'ref_z', 'ref_yaw', 'u_phi', 'u_theta', 'u_thrust', 'd_x', 'd_y', 'd_z',
               'observer', 'cmd_roll', 'cmd_pitch', 'cmd_yaw_rate', 'cmd_thrust')
