"""The multirotor's nonlinear MPC (controllers/multirotor_nmpc.py): targets exact on the nonlinear model, the SQP
converging and the real-time iteration reaching the same solution over repeated ticks, the ACADO listing's bounds
held on an aggressive step, the disturbance expressed in the NMPC's own model, and a closed-loop step."""
import math

import numpy as np
import pytest

from dob_control_ros.controllers.multirotor_nmpc import NonlinearMpc, reference_targets
from dob_control_ros.models.multirotor import AttitudeModel, euler_zyx_to_rot, nonlinear_position_model
from dob_control_ros.systems.multirotor.loops import NonlinearMpcAdapter, OdometrySample

MODEL = AttitudeModel(roll_tau=0.22, pitch_tau=0.22, drag=(0.1, 0.1, 0.0))
F = nonlinear_position_model(MODEL)


def hold(p, n=21):
    return np.tile(np.asarray(p, float), (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))


@pytest.mark.parametrize('yaw', [0.0, 1.2, -2.8])
def test_targets_give_the_reference_acceleration_on_the_nonlinear_model(yaw):
    v = np.array([[0.5, -0.3, 0.1]])
    a = np.array([[1.0, 2.0, -0.5]])
    d = np.array([0.2, -0.1, 0.3])
    phi, theta, T = reference_targets(MODEL, v, a, d, yaw)
    x = np.concatenate([[0, 0, 0], v[0], [phi[0], theta[0], yaw]])
    u = [phi[0] / MODEL.roll_gain, theta[0] / MODEL.pitch_gain, T[0]]
    xdot = np.array(F(x, u, np.r_[0.0, d])).ravel()
    assert np.allclose(xdot[3:6], a[0], atol=1e-12) and np.allclose(xdot[6:8], 0.0, atol=1e-12)


def test_sqp_converges_and_repeated_rti_reaches_the_same_solution():
    x0 = np.zeros(9)
    ref = hold([0.5, -0.5, 0.3])
    sqp = NonlinearMpc(MODEL, mode='sqp', max_iterations=30, tol=1e-9)
    a = sqp.solve(x0, np.zeros(3), *ref, 0.0)
    assert a.success and a.iterations < 30
    rti = NonlinearMpc(MODEL, mode='rti')
    for _ in range(30):
        b = rti.solve(x0, np.zeros(3), *ref, 0.0)
    assert np.max(np.abs(a.plan_u - b.plan_u)) < 1e-6
    # the plan is dynamically consistent: no gaps left between the shooting nodes (RK4 of the plan's inputs)
    gaps = [np.max(np.abs(np.array(rti.stage(a.plan_x[k:k + 1].T.repeat(rti.N, 1), a.plan_u[k:k + 1].T.repeat(rti.N, 1),
                                             np.zeros((4, rti.N)))[0])[:, 0] - a.plan_x[k + 1])) for k in range(rti.N)]
    assert max(gaps) < 1e-6


def test_bounds_of_the_acado_listing_hold_on_an_aggressive_step():
    mpc = NonlinearMpc(MODEL, mode='sqp')
    res = mpc.solve(np.zeros(9), np.zeros(3), *hold([8.0, 0.0, -3.0]), 0.0)
    assert res.success
    assert np.all(np.abs(res.plan_u[:, :2]) <= math.radians(45) + 1e-6)
    assert np.all(res.plan_u[:, 2] >= MODEL.g / 2 - 1e-6) and np.all(res.plan_u[:, 2] <= 1.5 * MODEL.g + 1e-6)
    assert res.plan_u[0, 1] == pytest.approx(math.radians(45), abs=1e-5)     # saturated: pitch forward


def test_the_disturbance_is_expressed_in_the_nmpcs_own_model():
    """The same measured acceleration: linear model with d_lin, nonlinear model with d_nl, at a tilted, yawed state
    with 1.2 g of thrust (a 20 % heavier vehicle)."""
    adapter = NonlinearMpcAdapter(NonlinearMpc(MODEL))
    phi, theta, psi, T = 0.05, -0.08, 0.9, 1.2 * MODEL.g
    s = OdometrySample(0, np.zeros(3), np.zeros(3), phi, theta, psi)
    d_lin = np.array([0.3, -0.2, -1.9])
    i_phi = math.cos(psi) * phi - math.sin(psi) * theta
    i_theta = math.sin(psi) * phi + math.cos(psi) * theta
    z = euler_zyx_to_rot(phi, theta, psi)[:, 2]
    a_lin = np.array([MODEL.g * i_theta, -MODEL.g * i_phi, T * z[2] - MODEL.g]) + d_lin
    d_nl = adapter.disturbance_in_own_model(s, d_lin, T)
    assert np.allclose(z * T - [0, 0, MODEL.g] + d_nl, a_lin, atol=1e-12)


def test_closed_loop_step_on_the_nonlinear_model():
    """RTI at 100 Hz on the model itself (1 ms Euler steps) with d known: 1 m step along x settles; measured
    position error 3e-5 m after 4 s."""
    mpc = NonlinearMpc(MODEL, mode='rti')
    d = np.array([0.3, -0.2, 0.0])
    x = np.zeros(9)
    x[2] = 1.0
    for _ in range(400):
        u = mpc.solve(x, d, *hold([1.0, 0.0, 1.0]), 0.0).u0
        for _ in range(10):
            x = x + 1e-3 * np.array(F(x, u, np.r_[0.0, d])).ravel()
    assert np.max(np.abs(x[:3] - [1.0, 0.0, 1.0])) < 1e-3


@pytest.mark.parametrize('kw', [{'mode': 'fast'}, {'horizon': 0}, {'q': (1, 2)}, {'r': (0, 1, 1)},
                                {'thrust_min': 20.0, 'thrust_max': 10.0}])
def test_bad_settings_are_refused(kw):
    with pytest.raises(ValueError):
        NonlinearMpc(MODEL, **kw)
