"""Unit tests of the DRMPC (seed 000) as pure code: model, constraints, closed loop, fallbacks."""
import numpy as np
import pytest

from dob_control_ros.controllers.drmpc import DisturbanceRejectionMPC, DrmpcParams
from dob_control_ros.models import unicycle as uc
from dob_control_ros.observers.wmr_dob import make_wmr_observer


@pytest.fixture(scope='module')
def mpc8():
    return DisturbanceRejectionMPC(DrmpcParams(horizon_steps=8, solver='ipopt'))


def test_prediction_is_the_euler_error_model(mpc8):
    res = mpc8.solve(np.array([0.3, -0.2]), 0.1, np.array([0.3, 0.1]), 0.05)
    # numpy rollout of the returned plan with the derived error dynamics (models/unicycle.py)
    p, th = np.array([0.3, -0.2]), 0.1
    pred = [p]
    for v, w in res.u_tilde_plan:
        p_dot, th_dot = uc.error_rate(p, th, [0.3, 0.1], [v, w], 0.2)
        p, th = p + 0.05 * p_dot, th + 0.05 * th_dot
        pred.append(p)
    np.testing.assert_allclose(res.predicted_p_rf, np.array(pred), atol=1e-6)


def test_linear_diamond_rows_equal_the_abs_definition():
    rng = np.random.default_rng(1)
    a, b = 1.0, 2.0
    for v, w in rng.uniform(-2.5, 2.5, size=(5000, 2)):
        linear = max(v / a + w / b, v / a - w / b, -v / a + w / b, -v / a - w / b) <= 1.0
        assert linear == (abs(v) / a + abs(w) / b <= 1.0)


@pytest.mark.parametrize('d_hat', [-0.9, -0.3, 0.0, 0.25, 0.8, 1.5])
def test_executed_command_inside_diamond_for_any_estimate(mpc8, d_hat):
    mpc8.reset()
    res = mpc8.solve(np.array([1.0, -0.5]), 0.4, np.array([0.3, 0.1]), d_hat)
    v, w = res.command
    assert abs(v) / 1.0 + abs(w) / 2.0 <= 1.0 + 1e-6
    if res.fallback == 'none':
        np.testing.assert_allclose(res.command, res.u_tilde0 - np.array([d_hat, 0.0]), atol=1e-12)


def _loop(mpc, observer, ticks=240, delta=0.05):
    dist = lambda t: 0.2 * np.sin(t) + 0.1 * np.sin(2 * t + 0.5)  # noqa: E731
    xi, u_r, prev, err, active = np.array([-0.6, -0.8, 0.0]), np.array([0.3, 0.1]), None, [], []
    observer.reset(xi)
    for k in range(ticks):
        t = k * delta
        if prev is not None:
            observer.advance(prev[0], prev[1], delta)
        p, th = uc.tracking_error(uc.leader_closed_form(np.zeros(3), u_r, t), xi)
        res = mpc.solve(p, th, u_r, observer.estimate(xi))
        err.append(np.linalg.norm(p))
        active.append(res.feasibility_active)
        if res.feasibility_active and res.fallback == 'none':
            assert mpc.feasibility_satisfied(res.predicted_p_rf, tol=1e-5)
        prev = (xi.copy(), res.command.copy())
        for j in range(10):
            xi = uc.rk4_step(uc.follower_rate, xi, delta / 10, res.command, dist(t + (j + 0.5) * delta / 10), 0.2)
    return float(np.sqrt(np.mean(np.array(err[ticks // 2:]) ** 2))), active


@pytest.mark.parametrize('N', [8, 80])
def test_closed_loop_dob2_beats_no_dob_and_activates_feasibility(N):
    mpc = DisturbanceRejectionMPC(DrmpcParams(horizon_steps=N, solver='ipopt'))
    rms2, active = _loop(mpc, make_wmr_observer('dob2', 0.05))
    mpc.reset()
    rms0, _ = _loop(mpc, make_wmr_observer('none', 0.05))
    assert rms2 < 0.01            # measured ~0.3-0.6 mm
    assert rms0 >= 3.0 * rms2     # issue acceptance ratio, in the pure loop
    assert any(active)
    if N == 8:   # Extension 1: 1 m off with T = 0.4 s cannot satisfy them at first; on once satisfiable
        assert not active[0]
    first = active.index(True)
    assert all(active[first:])             # and stays on


def test_solver_failure_runs_the_fallback_chain_and_stays_in_the_input_set():
    mpc = DisturbanceRejectionMPC(DrmpcParams(horizon_steps=8, solver='ipopt', max_iter=1))
    kinds = set()
    for k in range(6):
        res = mpc.solve(np.array([1.0, -0.8]), 0.5, np.array([0.3, 0.1]), 0.1)
        assert not res.success and res.fallback in ('shifted_plan', 'relaxed', 'stop')
        kinds.add(res.fallback)
        assert abs(res.command[0]) + abs(res.command[1]) / 2.0 <= 1.0 + 1e-6
    assert kinds and sum(mpc.counters[f] for f in ('shifted_plan', 'relaxed', 'stop')) == 6


@pytest.mark.parametrize('field, value', [('horizon_steps', 0), ('sample_time', -0.1), ('a', 0.0),
                                           ('epsilon', 10.0), ('solver', 'magic')])
def test_parameter_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        DisturbanceRejectionMPC(DrmpcParams(**{field: value}))
