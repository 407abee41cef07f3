"""Parameter schemas of the multirotor nodes (seed 002), declared once: the nodes declare them with rclpy, the
runner validates scenario files against them before launch, the re-run reads them. ROS-free.

Defaults: the vehicle is rotors_simulator's AscTec Hummingbird (models/multirotor.QuadrotorParams); the MPC
weights are mav_control_rw's published linear-MPC set (q_x 40/40/60, q_v 20/20/25, q_angle 20, r 35/35/2,
r_delta 0.3/0.3/0.0025) at the anchor's 0.1 s prediction step; the roll/pitch model (tau 0.22 s, gain 1.0) is
the identification of our plant's attitude loop (test_multirotor_models.py), the NMPC's bounds the seed's
ACADO listing (references within 45 deg, thrust g/2 .. 1.5 g)."""
import math

import numpy as np

from dob_control_ros.params import Param, ParameterError
from dob_control_ros.models.multirotor import GRAVITY, AttitudeModel, QuadrotorParams

CONTROLLER_TYPES = ('linear', 'nonlinear')
REFERENCE_TYPES = ('hover', 'sinusoid', 'figure_eight')

PLANT_PARAMS = [
    Param('step_period', 0.01, 'plant step and odometry period', 's', 0.001, 0.1),
    Param('integration_substeps', 4, 'RK4 steps per plant step; the attitude loop runs at each (4: 400 Hz)', '',
          1, 100),
    Param('vehicle.mass', 0.68, 'mass without payload (Hummingbird)', 'kg', 0.01, 100.0),
    Param('vehicle.arm_length', 0.17, 'rotor arm length', 'm', 0.01, 5.0),
    Param('vehicle.inertia', [0.007, 0.007, 0.012], 'diagonal inertia', 'kg m^2', 1e-6, 100.0, length=3),
    Param('vehicle.k_n', 8.54858e-6, 'rotor thrust constant k_n (F = k_n n^2)', 'N s^2', 1e-9, 1.0),
    Param('vehicle.k_m', 0.016, 'rotor moment constant k_m (M = k_m F)', 'm', 1e-6, 1.0),
    Param('vehicle.k_drag', 0.1 / GRAVITY, 'lumped rotor drag k_D (F_aero = f_T K_drag R^T v)', 's/m', 0.0, 1.0),
    Param('vehicle.n_max', 838.0, 'rotor speed limit', 'rad/s', 1.0, 1e4),
    Param('attitude.natural_frequency', [10.0, 10.0, 4.0], 'attitude loop w_n (roll, pitch, yaw)', 'rad/s',
          0.1, 200.0, length=3),
    Param('attitude.damping', [1.0, 1.0, 1.0], 'attitude loop damping ratio', '', 0.05, 10.0, length=3),
    Param('initial_position', [0.0, 0.0, 1.0], 'start position (world, z up)', 'm', -1e4, 1e4, length=3),
    Param('initial_yaw', 0.0, 'start yaw', 'rad', -10.0, 10.0),
    Param('disturbance.wind_force', [0.0, 0.0, 0.0], 'constant external force (world)', 'N', -100.0, 100.0,
          length=3),
    Param('disturbance.gust_amplitude', [0.0, 0.0, 0.0], 'gust: sum of sines per axis, amplitude of each',
          'N', 0.0, 100.0, length=3),
    Param('disturbance.gust_frequencies', [0.3, 0.7, 1.3], 'gust frequencies (phases from the seed)', 'rad/s',
          0.0, 100.0),
    Param('disturbance.gust_seed', 1, 'seed of the gust phases (runs are reproducible)', '', 0, 2**31 - 1),
    Param('disturbance.payload_mass', 0.0, 'payload: extra mass the controller does not know', 'kg', 0.0, 100.0),
    Param('disturbance.thrust_coefficient_error', 0.0, 'relative error of k_n (actual = (1 + e) k_n)', '',
          -0.9, 10.0),
    Param('odometry.position_noise_std', 0.0, 'odometry position noise', 'm', 0.0, 10.0),
    Param('odometry.velocity_noise_std', 0.0, 'odometry velocity noise', 'm/s', 0.0, 10.0),
    Param('odometry.attitude_noise_std', 0.0, 'odometry attitude noise (small-angle, per axis)', 'rad', 0.0, 1.0),
    Param('odometry.noise_seed', 2, 'noise generator seed', '', 0, 2**31 - 1),
    Param('odometry.position_quantum', 0.0, 'the position read on a grid of this step (0: not quantised)', 'm', 0.0,
          10.0),
    Param('odometry.delay_steps', 0, 'odometry published this many steps late (stamped when measured)', '', 0, 100),
    Param('cmd_timeout_s', 0.1, 'a command older than this is not applied: level attitude, failsafe thrust', 's',
          0.001, 10.0),
    Param('failsafe_thrust', 0.0, 'hover thrust of the failsafe (no valid command): level attitude and an altitude '
          'hold around it; 0 = learned in flight from the commanded thrust (a flight controller\'s hover-thrust '
          'estimate; before the first command: the weight without payload)', 'N', 0.0, 1000.0),
]


def vehicle_from_params(p):
    """The plant's true QuadrotorParams (payload added, thrust-coefficient error applied)."""
    try:
        return QuadrotorParams(mass=p['vehicle.mass'] + p['disturbance.payload_mass'], arm_length=p['vehicle.arm_length'],
                               inertia=tuple(p['vehicle.inertia']),
                               k_n=p['vehicle.k_n'] * (1.0 + p['disturbance.thrust_coefficient_error']),
                               k_m=p['vehicle.k_m'], k_drag=p['vehicle.k_drag'], n_max=p['vehicle.n_max'])
    except ValueError as exc:
        raise ParameterError(f"parameter 'vehicle.*': {exc}") from None


# mpc_controller (controller node) and multirotor_observer (the observer alone, with the controller's section).
MPC_PARAMS = [
    Param('controller.type', 'linear', "'linear': the offset-free linear MPC (ProxSuite QP); 'nonlinear': the NMPC "
          '(CasADi multiple shooting, Gauss-Newton SQP condensed onto ProxSuite)', choices=CONTROLLER_TYPES),
    Param('control_period', 0.01, 'controller period (one solve per odometry sample at most)', 's', 0.001, 1.0),
    Param('model.mass', 0.68, 'nominal mass (converts thrust: N = mass x (T + g) / (cos phi cos theta))', 'kg',
          0.01, 100.0),
    Param('model.roll_tau', 0.22, 'roll closed-loop time constant (identified from the plant)', 's', 0.001, 10.0),
    Param('model.roll_gain', 1.0, 'roll closed-loop dc gain', '', 0.01, 10.0),
    Param('model.pitch_tau', 0.22, 'pitch closed-loop time constant', 's', 0.001, 10.0),
    Param('model.pitch_gain', 1.0, 'pitch closed-loop dc gain', '', 0.01, 10.0),
    Param('model.drag', [0.1, 0.1, 0.0], 'linear drag deceleration per axis (ACADO drag_coefficient)', '1/s',
          0.0, 10.0, length=3),
    Param('mpc.dt', 0.1, 'prediction step (the anchor\'s 0.1 s)', 's', 0.005, 1.0),
    Param('mpc.horizon', 19, 'prediction steps N (linear: the anchor\'s 19; nonlinear: 20)', '', 1, 200),
    Param('mpc.q_x', [40.0, 40.0, 60.0, 20.0, 20.0, 25.0, 20.0, 20.0], 'state weights p, v, roll, pitch', '',
          0.0, 1e6, length=8),
    Param('mpc.r_u', [35.0, 35.0, 2.0], 'input weights roll_ref, pitch_ref, thrust', '', 1e-9, 1e6, length=3),
    Param('mpc.r_delta', [0.3, 0.3, 0.0025], 'input-rate weights (R_delta)', '', 0.0, 1e6, length=3),
    Param('mpc.tilt_max', math.radians(20.0), 'linear MPC: |roll_ref|, |pitch_ref| bound (ours: 20 deg, where the '
          'linearisation still holds to 2 %)', 'rad', 0.01, 1.5),
    Param('mpc.thrust_min', 0.5 * GRAVITY, 'mass-normalised thrust lower bound (ACADO: g/2)', 'm/s^2', 0.0, 100.0),
    Param('mpc.thrust_max', 1.5 * GRAVITY, 'mass-normalised thrust upper bound (ACADO: 1.5 g)', 'm/s^2', 0.1, 100.0),
    Param('linear.formulation', 'condensed', 'QP form (same solution)', choices=('condensed', 'sparse')),
    Param('nonlinear.horizon', 20, 'NMPC prediction steps N (the ACADO listing: 20)', '', 1, 200),
    Param('nonlinear.q', [300.0, 300.0, 500.0, 10.0, 10.0, 30.0, 20.0, 20.0], 'NMPC weights on p, v, roll, pitch '
          "(mav_control_rw's published NMPC set)", '', 0.0, 1e6, length=8),
    Param('nonlinear.r', [50.0, 50.0, 1.0], 'NMPC weights on roll_ref, pitch_ref and the vertical acceleration '
          '(ours)', '', 1e-9, 1e6, length=3),
    Param('nonlinear.tilt_max', math.radians(45.0), 'NMPC roll/pitch reference bound (ACADO: 45 deg)', 'rad',
          0.01, 1.5),
    Param('nonlinear.mode', 'rti', "'rti': one Gauss-Newton iteration per tick (real-time iteration); 'sqp': "
          'iterate to convergence', choices=('rti', 'sqp')),
    Param('nonlinear.max_iterations', 10, "SQP iterations at most ('sqp')", '', 1, 100),
    Param('solve_time_budget_s', 0.008, 'a solve longer than this is not used (the shifted plan is)', 's',
          1e-4, 1.0),
    Param('state_timeout_s', 0.1, 'odometry older than this: hover fallback (level, hover thrust)', 's',
          0.001, 10.0),
    Param('yaw_gain', 1.5, 'yaw-rate command = yaw_gain x wrap(yaw_ref - yaw)', '1/s', 0.0, 100.0),
    Param('yaw_rate_max', 1.0, 'yaw-rate command bound', 'rad/s', 0.0, 10.0),
    Param('reference.source', 'builtin', "'builtin': reference.type; 'topic': the trajectory_msgs/"
          'MultiDOFJointTrajectory of [x, y, z] on reference.topic (the reference node), timed from the first good '
          'sample like the built-in ones; no command before it has arrived (the plant stays unarmed), one beyond '
          "the thrust envelope refused (ERROR). reference.yaw is replaced by the trajectory's first heading",
          choices=('builtin', 'topic')),
    Param('reference.topic', '/reference/multidof_trajectory', "reference.source 'topic': its topic"),
    Param('reference.type', 'hover', 'built-in reference', choices=REFERENCE_TYPES),
    Param('reference.position', [0.0, 0.0, 1.0], 'hover point / centre of the path', 'm', -1e4, 1e4, length=3),
    Param('reference.amplitude', [1.0, 1.0, 0.0], 'sinusoid / figure-eight amplitude per axis', 'm', 0.0, 1e3,
          length=3),
    Param('reference.frequency', 0.5, 'sinusoid / figure-eight angular frequency', 'rad/s', 0.0, 100.0),
    Param('reference.yaw', 0.0, 'yaw reference', 'rad', -10.0, 10.0),
    Param('observer.mode', 'embedded', "'none': no disturbance estimate (d = 0); 'embedded': the observer runs in "
          "this node; 'node': the multirotor_observer node's estimate of the odometry sample used",
          choices=('none', 'embedded', 'node')),
    Param('observer.q_x', [1e-6] * 8, 'process noise variance per state and observer step', '', 0.0, 1e6, length=8),
    Param('observer.q_d', [1e-4, 1e-4, 1e-4], 'disturbance random-walk variance per step', '(m/s^2)^2',
          1e-12, 1e6, length=3),
    Param('observer.r', [1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 1e-5, 1e-5], 'measurement noise variance per state',
          '', 1e-12, 1e6, length=8),
    Param('observer.d_bound', 5.0, 'disturbance estimate clamp per axis', 'm/s^2', 0.0, 1e3),
    Param('observer.max_gap_s', 0.5, 'a gap between odometry samples longer than this restarts the observer (a '
          'shorter one is predicted across with the applied command)', 's',
          0.001, 10.0),
]


def attitude_model_from_params(p):
    try:
        return AttitudeModel(roll_tau=p['model.roll_tau'], roll_gain=p['model.roll_gain'], pitch_tau=p['model.pitch_tau'],
                             pitch_gain=p['model.pitch_gain'], drag=tuple(p['model.drag']))
    except ValueError as exc:
        raise ParameterError(f"parameter 'model.*': {exc}") from None


def make_observer_loop(p):
    """The observer loop of an MPC_PARAMS set (the controller's embedded one, the observer node's, the re-run's),
    discretised at control_period (one step per odometry sample)."""
    from dob_control_ros.observers.multirotor_dob import AugmentedStateObserver
    from dob_control_ros.systems.multirotor.loops import ObserverLoop
    try:
        obs = AugmentedStateObserver(attitude_model_from_params(p), p['control_period'], p['observer.q_x'],
                                     p['observer.q_d'], p['observer.r'], p['observer.d_bound'])
    except ValueError as exc:
        raise ParameterError(f"parameter 'observer.*': {exc}") from None
    return ObserverLoop(obs, p['observer.max_gap_s'])


def reference_feasibility(p, reference, g):
    """(error, warning) of a reference against the controller's thrust envelope and tilt bound (Reference)."""
    return reference.feasibility(g, p['mpc.thrust_max'], p['nonlinear.tilt_max'] if p['controller.type'] == 'nonlinear'
                                 else p['mpc.tilt_max'])


def make_mpc_loop(p):
    """The controller loop of an MPC_PARAMS set. A reference beyond the thrust envelope is refused
    (ParameterError); one beyond the tilt bound is accepted with loop.warning set (the node logs it)."""
    from dob_control_ros.controllers.multirotor_lmpc import LinearMpc
    from dob_control_ros.systems.multirotor.loops import LinearMpcAdapter, MpcLoop, Reference
    model = attitude_model_from_params(p)
    if p['mpc.thrust_min'] >= p['mpc.thrust_max']:
        raise ParameterError("parameters 'mpc.thrust_min' < 'mpc.thrust_max' required")
    g = model.g
    try:
        lmpc = LinearMpc(model, p['mpc.dt'], p['mpc.horizon'], p['mpc.q_x'], p['mpc.r_u'], p['mpc.r_delta'],
                         u_min=[-p['mpc.tilt_max'], -p['mpc.tilt_max'], p['mpc.thrust_min'] - g],
                         u_max=[p['mpc.tilt_max'], p['mpc.tilt_max'], p['mpc.thrust_max'] - g],
                         formulation=p['linear.formulation'])
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ParameterError(f"parameter 'mpc.*': {exc}") from None
    adapter = LinearMpcAdapter(lmpc)
    if p['controller.type'] == 'nonlinear':
        from dob_control_ros.controllers.multirotor_nmpc import NonlinearMpc
        from dob_control_ros.systems.multirotor.loops import NonlinearMpcAdapter
        try:
            nmpc = NonlinearMpc(model, p['mpc.dt'], p['nonlinear.horizon'], p['nonlinear.q'], p['nonlinear.r'],
                                tilt_max=p['nonlinear.tilt_max'], thrust_min=p['mpc.thrust_min'],
                                thrust_max=p['mpc.thrust_max'], mode=p['nonlinear.mode'],
                                max_iterations=p['nonlinear.max_iterations'])
        except ValueError as exc:
            raise ParameterError(f"parameter 'nonlinear.*': {exc}") from None
        solver = NonlinearMpcAdapter(nmpc)
    else:
        solver = adapter
    if p['reference.source'] == 'topic':
        reference, error, warning = None, '', ''      # set on arrival: MpcLoop.set_reference (the node)
    else:
        reference = Reference(p['reference.type'], p['reference.position'], p['reference.amplitude'],
                              p['reference.frequency'], p['reference.yaw'])
        error, warning = reference_feasibility(p, reference, g)
    if error:
        raise ParameterError(f"parameters 'reference.*': {error}")
    mass = p['model.mass']
    # Command thrust [N]: the MPC's bound on T with the tilt compensation's largest factor (1 / 0.5, MpcLoop).
    # The LQR fallback is the linear model's, for both controllers.
    loop = MpcLoop(solver, reference, mass, g, p['solve_time_budget_s'], (0.0, mass * p['mpc.thrust_max'] / 0.5),
                   p['yaw_gain'], p['yaw_rate_max'], lqr=(lmpc.lqr_gain(), adapter.targets, lmpc.u_min, lmpc.u_max))
    loop.warning = warning
    return loop
