"""Seed 002's multirotor models (models/multirotor.py), checked against physics and finite differences rather
than against the code under test: hover equilibrium, quaternion kinematics vs R' = R [w x], conservation of
angular momentum and energy in torque-free rotation (the seed's "-w x J" is -w x (J w)), the drag decelerating,
the yaw-frame angles giving x'' = g I_theta at any yaw, the allocation's signs, and the attitude loop's
closed-loop roll/pitch response identified as the first-order model the MPC uses."""
import math

import numpy as np
import pytest

from dob_control_ros.models.multirotor import (AttitudeController, AttitudeModel, QuadrotorBody, QuadrotorParams,
                                               QuadrotorState, body_angles, discretise, euler_zyx_to_rot,
                                               linear_position_model, nonlinear_position_model, quat_from_euler_zyx,
                                               quat_mul, quat_to_rot, rot_to_euler_zyx, yaw_frame_angles)

P = QuadrotorParams()


def hover_n_sq():
    return np.full(4, P.mass * P.g / (4 * P.k_n))


def state(phi=0.0, theta=0.0, psi=0.0, v=(0, 0, 0), w=(0, 0, 0)):
    return QuadrotorState(np.zeros(3), np.array(v, float), quat_from_euler_zyx(phi, theta, psi), np.array(w, float)).vector()


def test_hover_is_an_equilibrium():
    xdot = QuadrotorBody(P).derivative(state(psi=0.7), hover_n_sq(), np.zeros(3))
    assert np.max(np.abs(xdot)) < 1e-12


def test_quaternion_kinematics_match_r_dot_equals_r_omega_cross():
    body = QuadrotorBody(P)
    x = state(0.2, -0.3, 1.1, w=(0.4, -0.7, 0.9))
    qdot = body.derivative(x, hover_n_sq(), np.zeros(3))[6:10]
    h = 1e-7
    R_dot = (quat_to_rot(x[6:10] + h * qdot) - quat_to_rot(x[6:10] - h * qdot)) / (2 * h)
    w = x[10:13]
    wx = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    assert np.max(np.abs(R_dot - quat_to_rot(x[6:10]) @ wx)) < 1e-7


def test_torque_free_rotation_conserves_angular_momentum_and_energy():
    """With the rotors giving zero moments the body tumbles freely: R J w and w^T J w / 2 are constant. A sign slip
    in the gyroscopic term (the seed's '-w x J') breaks both (measured drift 1e-10 over 2 s at 1 ms)."""
    body = QuadrotorBody(P)
    x = state(w=(2.0, 0.5, 3.0))
    n_sq = hover_n_sq()                                    # equal rotors: zero roll/pitch moment
    n_sq = n_sq * np.array([1.0, 1.0, 1.0, 1.0])
    J = np.diag(P.inertia)
    assert np.allclose((P.allocation() @ (P.k_n * n_sq))[1:], 0.0, atol=1e-12)
    L0 = quat_to_rot(x[6:10]) @ J @ x[10:13]
    E0 = 0.5 * x[10:13] @ J @ x[10:13]
    for _ in range(2000):
        x = body.step(x, n_sq, np.zeros(3), 1e-3)
    assert np.max(np.abs(quat_to_rot(x[6:10]) @ J @ x[10:13] - L0)) < 1e-8
    assert abs(0.5 * x[10:13] @ J @ x[10:13] - E0) < 1e-8


def test_rotor_drag_decelerates_in_the_body_plane_only():
    """F_aero = f_T K_drag R^T v: at hover thrust a horizontal velocity is decelerated by g k_D v, a vertical
    one (K_drag's zero) not at all."""
    body = QuadrotorBody(P)
    acc = body.derivative(state(v=(1.0, -2.0, 0.5)), hover_n_sq(), np.zeros(3))[3:6]
    assert acc[0] == pytest.approx(-P.g * P.k_drag * 1.0) and acc[1] == pytest.approx(P.g * P.k_drag * 2.0)
    assert acc[2] == pytest.approx(0.0, abs=1e-12)


def test_allocation_signs():
    A = P.allocation()
    f = np.array([1.0, 0.0, 0.0, 0.0])                      # rotor 1 at +45 deg (front left of x, +y)
    T, mx, my, mz = A @ f
    assert T == 1.0 and mx > 0 and my < 0 and mz == pytest.approx(P.k_m)      # seed: M_1 = +k_m F_T,1
    assert np.linalg.matrix_rank(A) == 4


def test_euler_quaternion_and_matrix_agree_and_round_trip():
    for angles in [(0.1, -0.2, 0.3), (-0.5, 0.4, 3.0), (0.0, 0.0, -3.1)]:
        R = euler_zyx_to_rot(*angles)
        assert np.allclose(quat_to_rot(quat_from_euler_zyx(*angles)), R, atol=1e-14)
        assert np.allclose(rot_to_euler_zyx(R), angles, atol=1e-12)
        # the seed's z_axis is R's third column
        phi, theta, psi = angles
        z = [math.cos(psi) * math.sin(theta) * math.cos(phi) + math.sin(psi) * math.sin(phi),
             math.sin(psi) * math.sin(theta) * math.cos(phi) - math.cos(psi) * math.sin(phi),
             math.cos(theta) * math.cos(phi)]
        assert np.allclose(R[:, 2], z, atol=1e-14)


@pytest.mark.parametrize('psi', [0.0, 0.8, 2.5, -2.9])
def test_yaw_frame_angles_give_the_linear_models_acceleration_at_any_yaw(psi):
    """The full model's horizontal acceleration at small body roll/pitch equals the linear model's g I_theta,
    -g I_phi with the seed's rotation, to second order in the angles (0.01 rad here: error < 3e-4 m/s^2)."""
    body = QuadrotorBody(P)
    for phi, theta in [(0.01, 0.0), (0.0, 0.01), (0.007, -0.006)]:
        acc = body.derivative(state(phi, theta, psi), hover_n_sq(), np.zeros(3))[3:6]
        i_phi, i_theta = yaw_frame_angles(phi, theta, psi)
        assert acc[0] == pytest.approx(P.g * i_theta, abs=3e-4) and acc[1] == pytest.approx(-P.g * i_phi, abs=3e-4)
        assert np.allclose(body_angles(i_phi, i_theta, psi), (phi, theta), atol=1e-15)


def identify_first_order(axis, ref=math.radians(5.0), seconds=1.5, dt=0.0025):
    """(tau, k) of the best first-order fit y = k ref (1 - exp(-t / tau)) to the attitude loop's step."""
    body, att = QuadrotorBody(P), AttitudeController(P)
    x = state()
    t, y = [], []
    for k in range(int(seconds / dt)):
        refs = (ref, 0.0) if axis == 'roll' else (0.0, ref)
        x = body.step(x, att.rotor_speeds_squared(x, *refs, 0.0, 0.0, P.mass * P.g), np.zeros(3), dt)
        ang = rot_to_euler_zyx(quat_to_rot(x[6:10]))
        t.append((k + 1) * dt)
        y.append(ang[0] if axis == 'roll' else ang[1])
    t, y = np.array(t), np.array(y)
    best = None
    for tau in np.arange(0.05, 0.5, 0.001):
        basis = ref * (1 - np.exp(-t / tau))
        gain = basis @ y / (basis @ basis)
        err = float(np.sum((y - gain * basis) ** 2))
        if best is None or err < best[0]:
            best = (err, tau, gain)
    return best[1], best[2], y[-1] / ref


@pytest.mark.parametrize('axis', ['roll', 'pitch'])
def test_attitude_loop_identified_as_the_first_order_model_of_the_mpc_config(axis):
    """The plant's attitude loop (w_n 10 rad/s, zeta 1, run at the plant's 400 Hz) from a 5 deg step: identified
    tau 0.217 s, k 1.02 at 1 kHz and at 400 Hz (the fit of a critically damped second-order response; its final
    value is 1.000). config/multirotor_base.yaml gives the MPCs tau 0.22 s, k 1.0: asserted within 5 %."""
    import yaml
    from pathlib import Path
    cfg = yaml.safe_load((Path(__file__).resolve().parents[1] / 'config' / 'multirotor_base.yaml').read_text())
    model = cfg['mpc_controller']['ros__parameters']['model']
    tau, k, final = identify_first_order(axis)
    assert final == pytest.approx(1.0, abs=1e-3)
    assert tau == pytest.approx(model[f'{axis}_tau'], rel=0.05) and k == pytest.approx(model[f'{axis}_gain'], rel=0.05)


def test_discretisation_matches_the_matrix_exponential_definition_by_integration():
    """ZOH (A_d, B_d, B_dd) against a fine RK4 integration of the continuous model with u, d held."""
    m = AttitudeModel()
    A, B, Bd = linear_position_model(m)
    Ad, Bdd, Bddd = discretise(A, B, Bd, 0.1)
    x0, u, d = np.array([1, -2, 0.5, 0.3, -0.1, 0.2, 0.05, -0.04]), np.array([0.1, -0.2, 0.5]), np.array([0.3, -0.2, 0.1])
    x = x0.copy()
    f = lambda x: A @ x + B @ u + Bd @ d  # noqa: E731
    h = 1e-4
    for _ in range(1000):
        k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)  # noqa: E702
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.max(np.abs(Ad @ x0 + Bdd @ u + Bddd @ d - x)) < 1e-10


def test_nonlinear_model_linearises_to_the_linear_model_at_hover():
    """CasADi Jacobians of the NMPC's f at hover (yaw 0) equal the linear model's A, B (the linear model's T is
    the thrust deviation, the NMPC's the total mass-normalised thrust)."""
    import casadi as ca
    m = AttitudeModel(roll_tau=0.22, pitch_tau=0.25, roll_gain=1.0, pitch_gain=0.9, drag=(0.1, 0.2, 0.05))
    f = nonlinear_position_model(m)
    x, u = ca.SX.sym('x', 9), ca.SX.sym('u', 3)
    p = ca.DM([0.0, 0.0, 0.0, 0.0])
    jx = ca.Function('jx', [x, u], [ca.jacobian(f(x, u, p), x)])
    ju = ca.Function('ju', [x, u], [ca.jacobian(f(x, u, p), u)])
    x0, u0 = np.zeros(9), np.array([0.0, 0.0, m.g])
    A, B, _ = linear_position_model(m)
    assert np.allclose(np.array(jx(x0, u0))[:8, :8], A, atol=1e-12)
    assert np.allclose(np.array(ju(x0, u0))[:8], B, atol=1e-12)
    assert np.allclose(np.array(f(x0, u0, p)), 0.0)


@pytest.mark.parametrize('kw', [{'mass': 0.0}, {'k_drag': -1.0}, {'inertia': (1.0, 1.0)}, {'n_max': float('nan')}])
def test_bad_physical_parameters_are_refused(kw):
    with pytest.raises(ValueError):
        QuadrotorParams(**kw)


# The matrix forms of the seed's equations, as they stood before QuadrotorBody and AttitudeController were written
# in scalar arithmetic for speed: the reference the fast code must reproduce.
def _derivative_matrix_form(body, x, n_sq, f_ext):
    P = body.P
    v, q, w = x[3:6], x[6:10], x[10:13]
    R = quat_to_rot(q)
    f = P.k_n * n_sq
    total = float(np.sum(f))
    aero_b = total * (body.K_drag @ (R.T @ v))
    acc = (R @ (np.array([0.0, 0.0, total]) - aero_b) + f_ext) / P.mass - np.array([0.0, 0.0, P.g])
    w_dot = body.J_inv @ ((body.A @ f)[1:] - np.cross(w, body.J @ w))
    return np.concatenate([v, acc, 0.5 * quat_mul(q, np.array([0.0, *w])), w_dot])


def _rotor_speeds_matrix_form(att, x, roll_ref, pitch_ref, yaw_ref, yaw_rate_ref, thrust):
    R = quat_to_rot(x[6:10])
    w = x[10:13]
    R_d = euler_zyx_to_rot(roll_ref, pitch_ref, yaw_ref)
    E = R_d.T @ R - R.T @ R_d
    e_R = 0.5 * np.array([E[2, 1], E[0, 2], E[1, 0]])
    e_w = w - R.T @ R_d @ np.array([0.0, 0.0, yaw_rate_ref])
    moments = -att.k_R * e_R - att.k_w * e_w + np.cross(w, att.J @ w)
    f = att.A_inv @ np.concatenate([[thrust], moments])
    return np.clip(f, 0.0, att.f_max) / att.P.k_n, bool(np.any(np.clip(f, 0.0, att.f_max) != f))


def test_scalar_dynamics_and_attitude_loop_equal_their_matrix_forms():
    """Random states, rotor speeds, forces and references (including saturating thrusts): the plant's scalar
    derivative and attitude law agree with the matrix forms to 1e-12 (relative), saturation flag included. A
    sign slip in any term (drag, gyroscopic, moment arm, quaternion product) breaks this by O(1)."""
    rng = np.random.default_rng(7)
    P = QuadrotorParams()
    body, att = QuadrotorBody(P), AttitudeController(P, (12.0, 9.0, 4.0), (0.9, 1.1, 1.0))
    saturated = 0
    for _ in range(300):
        q = rng.normal(size=4)
        x = np.concatenate([rng.normal(size=3), rng.normal(size=3), q / np.linalg.norm(q), rng.normal(size=3) * 2])
        n_sq = rng.uniform(0.0, P.n_max ** 2, 4)
        f_ext = rng.normal(size=3)
        ref = np.linalg.norm(_derivative_matrix_form(body, x, n_sq, f_ext))
        assert np.max(np.abs(body.derivative(x, n_sq, f_ext) - _derivative_matrix_form(body, x, n_sq, f_ext))) \
            <= 1e-12 * ref
        args = (*rng.normal(scale=0.5, size=3), rng.normal(), rng.uniform(0.0, 1.5 * P.max_thrust))
        want, want_sat = _rotor_speeds_matrix_form(att, x, *args)
        got = att.rotor_speeds_squared(x, *args)
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * P.n_max ** 2) and att.saturated == want_sat
        saturated += want_sat
    assert 30 < saturated < 270          # both branches of the clipping were compared
