"""Seed 004's offset-free observer (eqs. 16-20): the rank condition (19), the two gain designs, convergence to
the true state and load, and the loop object's handling of bad samples."""
import numpy as np
import pytest

from dob_control_ros.models.flexible_arm import OUTPUT_MATRIX, IX1, IX2, load_for_deflection
from dob_control_ros.observers.offset_free import OffsetFreeObserver, rank_condition
from dob_control_ros.systems.flexible_arm.loops import Measurement, ObserverLoop
from dob_control_ros.systems.flexible_arm.schema import CONTROLLER_PARAMS, arm_from_params, make_observer, model_matrices

P0 = {p.name: p.default for p in CONTROLLER_PARAMS}
A, B, BL = model_matrices(P0)
ARM = arm_from_params(P0, 'model')


def test_rank_condition_19_holds_for_the_load_model_and_fails_for_the_seeds_literal_choices():
    assert rank_condition(A, OUTPUT_MATRIX, BL, np.zeros((2, 2))) == (10, 10)
    # an output disturbance (B_d = 0, C_d = I) on the free joints: not detectable
    assert rank_condition(A, OUTPUT_MATRIX, np.zeros((8, 2)), np.eye(2)) == (8, 10)
    # the seed's eq. 28 taken literally (d added to the deflection states x1, x2): not detectable either
    E = np.zeros((8, 2))
    E[IX1, 0] = E[IX2, 1] = 1.0
    assert rank_condition(A, OUTPUT_MATRIX, E, np.zeros((2, 2))) == (8, 10)
    with pytest.raises(ValueError, match=r'not detectable.*eq\. 19'):
        OffsetFreeObserver(A, B, OUTPUT_MATRIX, np.zeros((8, 2)), np.eye(2), pole_radius=0.5)


@pytest.mark.parametrize('design', ['kalman', 'poles'])
def test_observer_converges_to_the_true_state_and_load(design):
    obs = make_observer({**P0, 'observer.gain': design, 'observer.pole_radius': 0.7})
    ev = np.abs(obs.error_dynamics_eigenvalues())
    assert np.all(ev < 1.0)
    if design == 'poles':
        assert np.max(ev) == pytest.approx(0.7, abs=1e-6)
    d = load_for_deflection(ARM, (0.001, 0.001))
    x = np.zeros(8)
    rng = np.random.default_rng(3)
    loop = ObserverLoop(obs)
    u_prev = np.zeros(2)
    for k in range(500):                                     # 10 s at 0.02 s
        res = loop.step(Measurement(k, x[[2, 6]].copy(), u_prev))
        x_k = x.copy()
        u_prev = rng.normal(scale=0.05, size=2)              # excitation, as a controller's torques
        x = A @ x + B @ u_prev + BL @ d
    np.testing.assert_allclose(res.z[8:], d, rtol=1e-4)
    np.testing.assert_allclose(res.z[:8], x_k, atol=1e-6)   # the estimate of sample k is of x_k


def test_filter_form_equals_the_seeds_predictor_20():
    """Our a-posteriori filter and the seed's one-step predictor (20) with L = A_a K give the same a-priori
    estimates."""
    obs = make_observer(P0)
    rng = np.random.default_rng(5)
    zp_seed = np.zeros(10)
    ys, us = rng.normal(size=(30, 2)), rng.normal(size=(30, 2))
    obs.z = obs.z_pred = None
    for y, u in zip(ys, us):
        obs.update(y)
        zp_ours = obs.predict(u)
        zp_seed = (obs.A_a - obs.L @ obs.C_a) @ zp_seed + obs.B_a @ u + obs.L @ y
        np.testing.assert_allclose(zp_ours, zp_seed, atol=1e-9)


def test_loop_coasts_over_a_bad_measurement_and_restarts_after_unknown_torques():
    loop = ObserverLoop(make_observer(P0))
    assert loop.step(Measurement(0, None, np.zeros(2), 'nan')).event == 'lost'         # nothing to start from
    assert loop.step(Measurement(1, np.zeros(2), np.zeros(2))).event == 'reset'
    r = loop.step(Measurement(2, None, np.array([0.1, 0.0]), 'nan'))
    assert r.event == 'predicted' and np.all(np.isfinite(r.z))
    r = loop.step(Measurement(3, np.zeros(2), None, 'effort_nan'))
    assert r.event == 'lost' and np.all(np.isnan(r.z))
    assert loop.step(Measurement(4, np.zeros(2), np.zeros(2))).event == 'reset'


def test_design_without_disturbance_states():
    obs = make_observer({**P0, 'observer.disturbance_model': 'none'})
    assert obs.n_d == 0 and obs.A_a.shape == (8, 8)
