"""The multirotor's augmented-state observer (observers/multirotor_dob.py): stable error dynamics from the
computed gains, convergence to a constant disturbance on the linear model and on the nonlinear plant, and the
three bugs of the public anchor: the innovation sign, the drag sign in the prediction, yaw wrap-around."""
import math

import numpy as np
import pytest

from dob_control_ros.models.multirotor import (AttitudeController, AttitudeModel, QuadrotorBody, QuadrotorParams,
                                               QuadrotorState, quat_from_euler_zyx, quat_to_rot, rot_to_euler_zyx,
                                               yaw_frame_angles)
from dob_control_ros.observers.multirotor_dob import AugmentedStateObserver

MODEL = AttitudeModel(roll_tau=0.22, pitch_tau=0.22, drag=(0.1, 0.1, 0.0))
DT = 0.01
COV = dict(q_x=[1e-6] * 8, q_d=[1e-4] * 3, r=[1e-4] * 3 + [1e-3] * 3 + [1e-5] * 2)


def observer(model=MODEL, **kw):
    return AugmentedStateObserver(model, DT, **{**COV, **kw})


def test_gains_are_computed_and_the_error_dynamics_are_stable():
    obs = observer()
    eig = np.abs(obs.error_dynamics_eigenvalues())
    assert eig.max() < 1.0 and obs.L_x.shape == (8, 8) and obs.L_F.shape == (3, 8)
    # the disturbance gains act through the velocity innovations (d enters v')
    assert np.all(np.diag(obs.L_F[:, 3:6]) > 0)


def simulate_linear(obs, d_true, steps, u=np.zeros(3), x0=np.zeros(8)):
    x = x0.copy()
    for _ in range(steps):
        obs.update(x)
        obs.predict(u)
        x = obs.A @ x + obs.B @ u + obs.Bd @ d_true
    return obs.update(x)


def test_converges_to_a_constant_disturbance_on_the_linear_model():
    """Exact model, no noise: d_hat -> d (measured |error| 1e-9 after 20 s at 100 Hz)."""
    d = np.array([0.4, -0.3, -1.2])
    z = simulate_linear(observer(), d, 2000)
    assert np.max(np.abs(z[8:] - d)) < 1e-6


def test_innovation_sign():
    """The seed's printed update (C z - y) with a positive gain pushes the estimate away from the measurement:
    it diverges. Ours converges. The flipped sign, built from the same gains, is checked to diverge."""
    obs = observer()
    flipped = obs.A_a - (-obs.L) @ obs.C_a
    assert np.max(np.abs(np.linalg.eigvals(flipped))) > 1.0
    assert np.max(np.abs(obs.error_dynamics_eigenvalues())) < 1.0


def test_drag_sign_in_the_prediction_gives_no_phantom_disturbance():
    """A vehicle coasting at 2 m/s with drag and no disturbance: d_hat stays at zero. With the drag sign flipped
    in the prediction, the observer reports the missing deceleration as a force: 2 k_D v = 0.4 m/s^2."""
    good = observer()
    z = simulate_linear(good, np.zeros(3), 1500, x0=np.array([0, 0, 0, 2.0, 0, 0, 0, 0]))
    assert np.max(np.abs(z[8:])) < 1e-6
    wrong = observer(AttitudeModel(roll_tau=0.22, pitch_tau=0.22, drag=(0.1, 0.1, 0.0)))
    wrong.A_a[3, 3] = 2.0 - wrong.A_a[3, 3]      # +k_D v instead of -k_D v in the prediction (to first order)
    x = np.array([0, 0, 0, 2.0, 0, 0, 0, 0])
    for _ in range(1500):
        wrong.update(x)
        wrong.predict(np.zeros(3))
        x = good.A @ x
    assert abs(wrong.update(x)[8]) > 0.05


def test_yaw_wrap_around_does_not_jump_the_estimate():
    """The measured inertial-frame roll/pitch come from cos/sin of yaw: a vehicle tilted 0.05 rad yawing through
    +-pi gives continuous measurements (a difference of angles taken without wrapping would jump by ~2 pi)."""
    phi, theta = 0.05, -0.03
    before = yaw_frame_angles(phi, theta, math.pi - 1e-6)
    after = yaw_frame_angles(phi, theta, -math.pi + 1e-6)
    assert np.allclose(before, after, atol=1e-5)


def test_estimates_wind_and_a_mass_error_on_the_nonlinear_plant():
    """The nonlinear quadrotor at hover under its own attitude loop, 0.3 N of wind along x and a 20 % heavier
    payload than the nominal mass, thrust held at the nominal hover thrust: the observer's d (acceleration, in the
    nominal model) converges to F/m_true along x and to the weight's shortfall along z (measured within 2 % after
    3 s; asserted 5 %)."""
    P = QuadrotorParams(mass=0.68 * 1.2)
    body, att = QuadrotorBody(P), AttitudeController(P)
    obs = observer()
    x = QuadrotorState(q=quat_from_euler_zyx(0, 0, 0.3)).vector()
    f_ext = np.array([0.3, 0.0, 0.0])
    thrust = 0.68 * P.g                                  # the nominal hover thrust
    for k in range(300):
        phi, theta, psi = rot_to_euler_zyx(quat_to_rot(x[6:10]))
        y = np.concatenate([x[0:3], x[3:6], yaw_frame_angles(phi, theta, psi)])
        obs.update(y)
        obs.predict(np.array([0.0, 0.0, thrust / 0.68 - P.g]))
        for _ in range(10):
            x = body.step(x, att.rotor_speeds_squared(x, 0.0, 0.0, 0.3, 0.0, thrust), f_ext, DT / 10)
    d = obs.d_hat
    assert d[0] == pytest.approx(0.3 / P.mass, rel=0.05)
    assert d[2] == pytest.approx(thrust / P.mass - P.g - (thrust / 0.68 - P.g), rel=0.05)


@pytest.mark.parametrize('kw', [{'q_d': [0.0, 1, 1]}, {'r': [1.0] * 7}, {'q_x': [float('nan')] * 8}])
def test_bad_covariances_are_refused(kw):
    with pytest.raises(ValueError):
        observer(**kw)
