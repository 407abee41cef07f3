"""Parameter schemas of the flexible-arm nodes (seed 004), declared once: the nodes declare them with rclpy, the
runner validates scenario files against them before launch, the re-runs read them. ROS-free.

Physical defaults: the Quanser 2-DOF Serial Flexible Link (2DSFL), from Quanser's own setup script
config_2dsfl.m (2011; see config/flexarm_base.yaml for each value's line): hub inertias J11 = Kg1^2 Jm1 + J1fix
= 0.0635 and J21 = 0.00302 kg m^2 (rotor reflected through the 100:1 and 50:1 harmonic drives), link 1 loaded
with stage 2 about joint 1 J12 = 0.17043 less stage 2's own rotating parts (J2fix 0.00044, J22 0.0064) =
0.1636, link 2 with its tip load J22 = 0.0064 kg m^2, link stiffnesses Ks1 = 39.96 and Ks2 = 6.86 N m/rad, link-2
damping B22 = 0.0856 N m s/rad (Quanser neglects link 1's). Quanser's hub dampings B11 = 4.0, B21 = 1.5 were
tuned on its voltage-driven step response (they contain the motors' back-EMF); our input is torque, so the joint
friction is 0.
"""
import math

import numpy as np

from dob_control_ros.models.flexible_arm import FlexibleArmParams
from dob_control_ros.params import Param, ParameterError

CONTROLLER_TYPES = ('state_feedback', 'state_mpc', 'output_mpc')
REFERENCE_SOURCES = ('step', 'topic')

_ARM = [
    ('hub_inertia', [0.0635, 0.00302], 'hub inertias M1, M2 (rotor through the gear + hub)', 'kg m^2', 1e-6, 100.0),
    ('link_inertia', [0.1636, 0.0064], 'link inertias m1 (about joint 1, stage 2 as a tip load), m2 (with payload)',
     'kg m^2', 1e-6, 100.0),
    ('stiffness', [39.96, 6.86], 'link stiffnesses k1, k2', 'N m/rad', 1e-3, 1e6),
    ('link_damping', [0.0, 0.0856], 'link structural damping c1, c2', 'N m s/rad', 0.0, 1e3),
    ('joint_friction', [0.0, 0.0], 'viscous joint friction b1, b2', 'N m s/rad', 0.0, 1e3),
]


def _arm_params(prefix):
    return [Param(f'{prefix}.{name}', list(d), desc, unit, lo, hi, length=2) for name, d, desc, unit, lo, hi in _ARM]


def arm_from_params(p, prefix):
    try:
        return FlexibleArmParams(**{name: tuple(p[f'{prefix}.{name}']) for name, *_ in _ARM})
    except ValueError as exc:
        raise ParameterError(f"parameter '{prefix}.*': {exc}") from None


PLANT_PARAMS = [
    Param('control_period', 0.02, 'sample period: a measurement is published and a command applied (zero-order hold) '
          'per period', 's', 0.001, 1.0),
    Param('substep_s', 0.001, 'exact zero-order-hold integration step inside a period (the intersample motion)', 's',
          1e-5, 0.1),
    *_arm_params('arm'),
    Param('initial_state', [0.0] * 8, 'x(0) in the seed\'s order [x1, x1\', s1, s1\', x2, x2\', s2, s2\']', '',
          -100.0, 100.0, length=8),
    Param('torque_limit', [100.0, 100.0], 'actuator saturation (a command beyond it is clipped and counted)', 'N m',
          1e-6, 1e4, length=2),
    Param('noise.snr_db', 0.0, 'measurement noise on the joint angles at this SNR (0: none); sigma = '
          'noise.signal_amplitude / 10^(snr/20)', 'dB', 0.0, 300.0),
    Param('noise.signal_amplitude', math.pi / 3, 'the signal level the SNR refers to (the seed\'s step)', 'rad',
          1e-9, 100.0),
    Param('noise.seed', 4, 'noise generator seed (runs are reproducible)', '', 0, 2**31 - 1),
    # The joint sensors beyond the seed's white noise (models/sensors.py, as every plant's): ideal by default; the
    # seed names no encoder.
    Param('sensor.counts_per_rev', [0.0, 0.0], 'encoder counts per joint revolution (0 = not quantised)', '', 0.0,
          1e9, length=2),
    Param('sensor.delay_samples', 0, 'whole control periods between the true angles and joint_states', '', 0, 10000),
    Param('load.deflection', [0.0, 0.0], 'constant link load torques sized to deflect the links this much at rest '
          '(the seed\'s eq. 28: 0.001)', 'rad', -1.0, 1.0, length=2),
    Param('load.start_s', 0.0, 'the load acts from this simulated time on', 's', 0.0, 1e6),
    Param('fault.nan_samples', [-1], 'sample indices published with NaN joint angles and a NaN state (fault '
          'injection for the tests; -1: none)', '', -1, 10**9),
    Param('sim_duration_s', 6.0, 'simulated seconds of a run (the plant then holds and tells the runner)', 's',
          0.0, 1e6),
    Param('cmd_timeout_s', 2.0, 'lockstep: wait this long (wall clock, a stall of the plant itself not counted: '
          'nodes/common.AnswerWait) for the answer to a sample, then apply zero torque over the period (counted)', 's', 0.01, 60.0),
    Param('activation_subscribers', 2, 'start once /flex/joint_states and /flex/state have this many readers '
          'together (the recorder, the observer or the controller)', '', 1, 100),
]

CONTROLLER_PARAMS = [
    Param('controller.type', 'output_mpc', "'state_feedback': the LQR baseline on the true state; 'state_mpc': the "
          "terminal-set MPC on the true state (eq. 15); 'output_mpc': target selection (eq. 21) + MPC on the "
          "observer node's [x_hat; d_hat] (eqs. 16-22)", choices=CONTROLLER_TYPES),
    Param('control_period', 0.02, 'the model\'s sample time (must equal the plant\'s)', 's', 0.001, 1.0),
    *_arm_params('model'),
    Param('mpc.horizon', 20, 'prediction steps N', '', 1, 500),
    Param('mpc.q', [20.0, 50.0, 500.0, 40.0, 20.0, 50.0, 500.0, 40.0], 'state weights (the seed\'s Q diagonal)', '',
          0.0, 1e8, length=8),
    Param('mpc.r', [0.01, 0.01], 'input weights (ours: the seed\'s R = 0 leaves the DARE ill-posed)', '', 1e-9, 1e8,
          length=2),
    Param('mpc.terminal_extra_steps', 2, 'rows of the output-admissible set beyond its determinedness index k* '
          '(k* is found for the reference\'s target; the extra steps cover nearby targets)', '', 0, 200),
    Param('mpc.max_iter', 500, 'ProxSuite iterations per solve', '', 1, 100000),
    Param('mpc.eps_abs', 1e-7, 'ProxSuite absolute tolerance', '', 1e-12, 1.0),
    Param('mpc.preview', False, "track a topic reference over the horizon (ours; the seed regulates): the target of "
          'y_r(t + k control_period) at every predicted sample k = 0..N, the stage costs about them and the terminal '
          "set about the last (controllers/flexible_arm_mpc.TerminalSetMpc); needs reference.source 'topic' and an "
          'MPC; false: regulate to the target of y_r(t), which lags a moving reference by the closed loop'),
    Param('constraints.deflection_max', math.radians(2.0), '|x1|, |x2| (Quanser\'s allowable deflection, 2 deg)',
          'rad', 1e-6, 10.0),
    Param('constraints.joint_angle_max', math.pi, '|s1|, |s2| (the seed\'s pi)', 'rad', 1e-3, 100.0),
    Param('constraints.joint_rate_max', [2 * math.pi, 2 * math.pi], "|s1'|, |s2'| (the seed's 2 pi)", 'rad/s', 1e-3,
          1e3, length=2),
    Param('constraints.workspace_bound', 5 * math.pi / 6, '|x1 + s1 + x2 + s2| (eq. 8; ours: the seed\'s pi/2 '
          'excludes its own reference, 2 pi/3)', 'rad', 1e-3, 100.0),
    Param('constraints.torque_max', [100.0, 100.0], '|T1|, |T2| (the seed\'s 100)', 'N m', 1e-6, 1e4, length=2),
    Param('reference.joint_angles', [math.pi / 3, math.pi / 3], 'y_r = [s1, s2] (the seed\'s step); with a topic '
          'reference the design target of the terminal set only', 'rad', -100.0, 100.0, length=2),
    Param('reference.source', 'step', "'step': hold reference.joint_angles; 'topic': the set point y_r(t) of the "
          'trajectory_msgs/JointTrajectory of joint1, joint2 on reference.topic (the reference node), timed from the '
          'first usable sample (the first the law runs on), target selection (eq. 21) at every sample; a sample '
          'before it arrives is answered when it comes, and one that leaves the joint, rate or workspace bounds is '
          'refused', choices=REFERENCE_SOURCES),
    Param('reference.topic', '/reference/joint_trajectory', "reference.source 'topic': its topic"),
    Param('target.q_s', 1e4, 'target selection: weight of |C x_r - y_r|^2', '', 1e-6, 1e12),
    Param('target.r_s', 1e-6, 'target selection: weight of |u_r|^2', '', 0.0, 1e12),
    Param('observer.disturbance_model', 'load', "'load': d = link load torques (offset-free); 'none': x only (the "
          "design without disturbance states)", choices=('load', 'none')),
    Param('observer.gain', 'kalman', "'kalman': steady-state Kalman filter; 'poles': pole placement at "
          'observer.pole_radius', choices=('kalman', 'poles')),
    Param('observer.q_x', [1e-8] * 8, 'Kalman: process noise variance per state and step', '', 0.0, 1e6, length=8),
    Param('observer.q_d', [1e-6, 1e-6], 'Kalman: load random-walk variance per step', '(N m)^2', 1e-15, 1e6,
          length=2),
    Param('observer.r', [1.1e-8, 1.1e-8], 'Kalman: measurement noise variance (80 dB on pi/3: sigma 1.05e-4 rad)',
          'rad^2', 1e-15, 1e3, length=2),
    Param('observer.pole_radius', 0.8, 'poles: radius of the error dynamics\' poles (the seed\'s Fig. 11 sweep)',
          '', 0.0, 0.999),
]


def model_matrices(p):
    """(A, B, B_load) discretised at control_period, the controller's and observer's model."""
    from dob_control_ros.models.flexible_arm import continuous_model, discretise
    A, B, B_load = continuous_model(arm_from_params(p, 'model'))
    return discretise(A, B, p['control_period'], B_load)


def constraints_from_params(p):
    from dob_control_ros.controllers.flexible_arm_mpc import LinearConstraints
    from dob_control_ros.models.flexible_arm import IS1, IS2, IX1, IX2
    dm, am = p['constraints.deflection_max'], p['constraints.joint_angle_max']
    r1, r2 = p['constraints.joint_rate_max']
    upper = np.array([dm, np.inf, am, r1, dm, np.inf, am, r2])
    w = np.zeros(8)
    w[[IX1, IS1, IX2, IS2]] = 1.0
    return LinearConstraints.build(-upper, upper, p['constraints.torque_max'], w, p['constraints.workspace_bound'])


def reference_problem(p, positions=None, velocities=None, what='reference joint angles'):
    """Why a reference cannot be held, or None: ``positions`` (rows of [s1, s2]; default reference.joint_angles)
    outside the joint or workspace bounds (at a steady state the deflections are zero, so the workspace row is
    s1 + s2), or ``velocities`` beyond the joint-rate bounds."""
    Y = np.atleast_2d(np.asarray(p['reference.joint_angles'] if positions is None else positions, dtype=float))
    am, wb = p['constraints.joint_angle_max'], p['constraints.workspace_bound']
    worst = int(np.argmax(np.max(np.abs(Y), axis=1)))
    if np.any(np.abs(Y) > am):
        return f'{what} {Y[worst].tolist()} beyond constraints.joint_angle_max {am:g} rad'
    tip = Y.sum(axis=1)
    if np.any(np.abs(tip) > wb):
        k = int(np.argmax(np.abs(tip)))
        return (f'{what}: tip direction s1 + s2 = {tip[k]:.4g} rad outside the workspace set '
                f'|x1 + s1 + x2 + s2| <= constraints.workspace_bound {wb:.4g} rad (eq. 8)')
    if velocities is not None:
        V = np.abs(np.atleast_2d(np.asarray(velocities, dtype=float)))
        rate = np.asarray(p['constraints.joint_rate_max'], dtype=float)
        if np.any(V > rate):
            j = int(np.argmax(np.max(V, axis=0) / rate))
            return (f'{what}: joint{j + 1} moves at {V[:, j].max():.4g} rad/s, beyond constraints.joint_rate_max '
                    f'{rate[j]:.4g} rad/s')
    return None


def trajectory_problem(p, traj, samples_per_interval=8):
    """Why a received trajectory (models/references.SampledTrajectory of [s1, s2]) cannot be followed, or None:
    its points and the quintic between them (``samples_per_interval`` each) within reference_problem's bounds."""
    t = traj.t
    if t.size > 1:
        u = np.arange(samples_per_interval) / samples_per_interval
        t = np.append((t[:-1, None] + np.diff(t)[:, None] * u).ravel(), t[-1])
    P, V, _ = traj.at_times(t)
    return reference_problem(p, P, V, 'reference trajectory')


def disturbance_model(p, B_load):
    """(B_d, C_d) of the observer: the load torques (offset-free) or none."""
    if p['observer.disturbance_model'] == 'none':
        return np.zeros((8, 0)), np.zeros((2, 0))
    return B_load, np.zeros((2, 2))


def make_observer(p):
    """The offset-free observer of a CONTROLLER_PARAMS set (the observer node's, the re-run's)."""
    from dob_control_ros.models.flexible_arm import OUTPUT_MATRIX
    from dob_control_ros.observers.offset_free import OffsetFreeObserver
    A, B, B_load = model_matrices(p)
    B_d, C_d = disturbance_model(p, B_load)
    k = B_d.shape[1]
    try:
        if p['observer.gain'] == 'poles':
            return OffsetFreeObserver(A, B, OUTPUT_MATRIX, B_d, C_d, pole_radius=p['observer.pole_radius'])
        return OffsetFreeObserver(A, B, OUTPUT_MATRIX, B_d, C_d, q_x=p['observer.q_x'], q_d=p['observer.q_d'][:k],
                                  r=p['observer.r'])
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ParameterError(f"parameter 'observer.*': {exc}") from None


def make_observer_loop(p):
    from dob_control_ros.systems.flexible_arm.loops import ObserverLoop
    return ObserverLoop(make_observer(p))


def make_controller_loop(p):
    """The controller loop of a CONTROLLER_PARAMS set; a reference outside the constraints is refused
    (ParameterError), as is a horizon from which the step is infeasible."""
    from dob_control_ros.controllers.flexible_arm_mpc import TargetSelector, TerminalSetMpc
    from dob_control_ros.models.flexible_arm import OUTPUT_MATRIX
    from dob_control_ros.systems.flexible_arm.loops import ControllerLoop
    why = reference_problem(p)
    if why:
        raise ParameterError(f"parameter 'reference.joint_angles': {why}")
    A, B, B_load = model_matrices(p)
    c = constraints_from_params(p)
    selector = TargetSelector(A, B, OUTPUT_MATRIX, B_load, c, p['target.q_s'], p['target.r_s'])
    y_r = np.asarray(p['reference.joint_angles'], dtype=float)
    x_r, u_r, status, _, err = selector.solve(y_r, np.zeros(2))
    if status != 'solved' or err > 1e-6:
        raise ParameterError(f"parameter 'reference.joint_angles': no admissible steady state for {y_r.tolist()} "
                             f'(target selection: {status}, output error {err:.3g} rad)')
    try:
        mpc = TerminalSetMpc(A, B, np.diag(p['mpc.q']), np.diag(p['mpc.r']), p['mpc.horizon'], c,
                             design_target=(x_r, u_r), extra_steps=p['mpc.terminal_extra_steps'],
                             max_iter=p['mpc.max_iter'], eps_abs=p['mpc.eps_abs'])
    except (ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        raise ParameterError(f"parameter 'mpc.*': {exc}") from None
    if p['mpc.preview'] and (p['reference.source'] != 'topic' or p['controller.type'] == 'state_feedback'):
        raise ParameterError("parameter 'mpc.preview' needs reference.source 'topic' (a held set point has nothing "
                             'to preview) and controller.type state_mpc or output_mpc (got '
                             f"{p['reference.source']!r}, {p['controller.type']!r})")
    return ControllerLoop(p['controller.type'], mpc, selector, y_r,
                          preview_period_s=p['control_period'] if p['mpc.preview'] else None)


def make_plant_loop(pp):
    """The plant's loop of a PLANT_PARAMS set (the plant node's, the in-process closed loop's)."""
    from dob_control_ros.models.flexible_arm import load_for_deflection
    from dob_control_ros.systems.flexible_arm.loops import PlantLoop
    from dob_control_ros.models.sensors import SensorSpec
    arm = arm_from_params(pp, 'arm')
    sigma = 0.0 if pp['noise.snr_db'] <= 0.0 else pp['noise.signal_amplitude'] / 10.0 ** (pp['noise.snr_db'] / 20.0)
    sensor = SensorSpec(counts_per_rev=tuple(pp['sensor.counts_per_rev']), noise_std=(sigma,),
                        delay_samples=int(pp['sensor.delay_samples']), seed=int(pp['noise.seed']))
    try:
        return PlantLoop(arm, pp['control_period'], pp['substep_s'], pp['initial_state'], pp['torque_limit'],
                         load_for_deflection(arm, pp['load.deflection']), pp['load.start_s'], sensor,
                         pp['fault.nan_samples'])
    except ValueError as exc:
        raise ParameterError(f"parameters 'control_period' / 'substep_s' / 'sensor.*': {exc}") from None


def closed_loop(pp, cp, duration_s):
    """The scenario's closed loop in this process, in the nodes' lockstep order (plant sample -> observer ->
    controller -> plant advance), on the same loop objects: for sweeps and what-ifs that need no bag. Returns
    {'x': (K, 8), 'u': (K, 2), 'z': (K, n_z) or None, 'fallbacks': {...}}; a node run of the same parameters
    records the same numbers (test_flexible_arm_scenarios.py)."""
    from dob_control_ros.systems.flexible_arm.loops import Measurement
    if cp['reference.source'] == 'topic':
        raise ParameterError("closed_loop holds reference.joint_angles: it has no topic reference (reference.source "
                             "'topic'); run the scenario's nodes instead")
    plant, ctrl = make_plant_loop(pp), make_controller_loop(cp)
    obs = make_observer_loop(cp) if cp['controller.type'] == 'output_mpc' else None
    xs, us, zs = [], [], []
    for _ in range(int(round(duration_s / pp['control_period'])) + 1):
        smp = plant.sample()
        if obs is not None:
            y_ok = bool(np.all(np.isfinite(smp.y)))
            z = obs.step(Measurement(smp.stamp_ns, smp.y if y_ok else None, smp.u_applied, None if y_ok else 'nan')).z
            value = z
            zs.append(z)
        else:
            value = smp.x
        u = ctrl.tick(value).command if np.all(np.isfinite(value)) else ctrl.safe()[0]
        xs.append(smp.x)
        us.append(u)
        plant.advance(u)
    return {'x': np.array(xs), 'u': np.array(us), 'z': np.array(zs) if zs else None, 'fallbacks': dict(ctrl.counts)}
