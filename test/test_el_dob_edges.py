"""Edges of the seed-003 observers (observers/el_dob.py) that the derivation tests in test_el_observers.py do not
reach: the general NDOB (2) stepped by hand, the finite-difference gain, refusals and their messages (a node prints
them as the reason it will not start), the accepted forms of X, the bound and the anti-windup bookkeeping, how a
late sample is split into Euler steps, and the factory's defaults. Written against surviving mutants
(tools/mutation_score.py); every expected value is a hand calculation or the docstrings' equations written out here.
"""
import math

import numpy as np
import pytest
from scipy.linalg import eigh

from dob_control_ros.models.el import PhantomOmniModel, TwoLinkPlanarArm
from dob_control_ros.observers.el_dob import (EulerLagrangeNDOB, LinearDisturbanceObserver, NoDisturbanceObserver,
                                              NonlinearDisturbanceObserver, VelocityDisturbanceObserver,
                                              make_el_observer, numerical_jacobian)


def arm():
    """The seed's slave arm (Fig. 13): point masses 1.5 kg, links 0.5 m."""
    return TwoLinkPlanarArm(1.5, 1.5, 0.5, 0.5)


Q = np.array([0.3, 1.4])
QD = np.array([0.5, -0.8])


# =========================================================================== general NDOB (2), by hand
# x = [x0, x1], one input u and one disturbance d:
#   f(x) = [x1, -2 x0 - 0.5 x1^2],  g1(x) = [0, 1 + 0.1 x0]^T,  g2 = [0, 1]^T,  p(x) = 4 x1 + x1^3
# so L_d = dp/dx = [0, 4 + 3 x1^2] (5).
def f_ex(x):
    return np.array([x[1], -2.0 * x[0] - 0.5 * x[1] ** 2])


def g1_ex(x):
    return np.array([[0.0], [1.0 + 0.1 * x[0]]])


def g2_ex(x):
    return np.array([[0.0], [1.0]])


def p_ex(x):
    return np.array([4.0 * x[1] + x[1] ** 3])


X_EX = np.array([0.3, -0.5])
# at X_EX: p = -2 - 0.125 = -2.125;  L_d = [0, 4.75];  f = [-0.5, -0.725];  g1 u (u = 2) = [0, 2.06];  g2 p = [0, -2.125]
# drift f + g1 u + g2 p = [-0.5, -0.79];  L_d drift = -3.7525;  L_d g2 = 4.75;  z' = -4.75 z + 3.7525


def test_general_ndob_has_no_state_before_reset():
    """z is None until reset(): there is no estimate to give yet."""
    obs = NonlinearDisturbanceObserver(f_ex, g1_ex, g2_ex, p_ex)
    assert obs.z is None


def test_general_ndob_reset_estimate_and_one_euler_step_by_hand():
    """reset makes d_hat = the given estimate (0 by default); d_hat = z + p(x); z' of (2); advance is one Euler step."""
    obs = NonlinearDisturbanceObserver(f_ex, g1_ex, g2_ex, p_ex, gain=lambda x: [[0.0, 4.0 + 3.0 * x[1] ** 2]])
    obs.reset(X_EX)                                           # default: d_hat(0) = 0
    est = obs.estimate(X_EX)
    assert est.dtype == np.float64
    np.testing.assert_allclose(est, [0.0], atol=1e-15)
    np.testing.assert_allclose(obs.z, [2.125], rtol=1e-15)    # z = 0 - p
    obs.reset(X_EX, estimate=[1.5])
    np.testing.assert_allclose(obs.z, [3.625], rtol=1e-15)    # z = 1.5 - (-2.125)
    np.testing.assert_allclose(obs.estimate(X_EX), [1.5], rtol=1e-15)
    # at another x the estimate moves with p: p([0.3, 0.2]) = 0.8 + 0.008
    np.testing.assert_allclose(obs.estimate([0.3, 0.2]), [3.625 + 0.808], rtol=1e-14)
    # z' = -4.75 * 3.625 + 3.7525 = -13.46625, with the state's own z and with a z given
    np.testing.assert_allclose(obs.z_rate(X_EX, [2.0]), [-13.46625], rtol=1e-12)
    np.testing.assert_allclose(obs.z_rate(X_EX, [2.0], z=np.array([1.0])), [-4.75 + 3.7525], rtol=1e-12)
    obs.advance(X_EX, [2.0], 0.01)
    np.testing.assert_allclose(obs.z, [3.625 - 0.1346625], rtol=1e-12)
    np.testing.assert_allclose(obs.estimate(X_EX), [1.5 - 0.1346625], rtol=1e-12)


def test_general_ndob_gain_by_central_differences_uses_the_given_step():
    """Without an analytic gain, L_d is dp/dx by central differences with fd_step (default 1e-6) scaled by max(1, |x|).
    For the cubic part the central difference is exactly 3 x^2 + h^2."""
    obs = NonlinearDisturbanceObserver(f_ex, g1_ex, g2_ex, p_ex)
    np.testing.assert_allclose(obs.gain(X_EX), [[0.0, 4.75]], rtol=0, atol=1e-8)
    coarse = NonlinearDisturbanceObserver(f_ex, g1_ex, g2_ex, p_ex, fd_step=0.1)   # h = 0.1: 4 + 0.75 + 0.01
    np.testing.assert_allclose(coarse.gain(X_EX), [[0.0, 4.76]], rtol=0, atol=1e-12)


def test_general_ndob_analytic_gain_is_evaluated_at_x_and_made_2d():
    """An analytic gain is called with the state and its 1-D result taken as a 1 x n matrix."""
    obs = NonlinearDisturbanceObserver(f_ex, g1_ex, g2_ex, p_ex, gain=lambda x: np.array([0.0, 4.0 + 3.0 * x[1] ** 2]))
    g = obs.gain(X_EX)
    assert g.shape == (1, 2)
    np.testing.assert_array_equal(g, [[0.0, 4.75]])


# =========================================================================== numerical_jacobian
def test_numerical_jacobian_default_step_is_accurate():
    """Default step 1e-6: the Jacobian of a nonlinear map to ~1e-8."""
    fun = lambda x: np.array([x[0] ** 3, x[0] * x[1]])
    np.testing.assert_allclose(numerical_jacobian(fun, [0.5, 2.0]), [[0.75, 0.0], [2.0, 0.5]], rtol=0, atol=1e-8)


def test_numerical_jacobian_accepts_an_integer_point():
    """An integer x is taken as floats (the +/- h perturbation must not be truncated or refused)."""
    fun = lambda x: np.array([x[0] ** 3, x[0] * x[1]])
    np.testing.assert_allclose(numerical_jacobian(fun, [1, 2]), [[3.0, 0.0], [2.0, 1.0]], rtol=0, atol=1e-7)


def test_numerical_jacobian_step_is_relative_to_max_1_abs_x():
    """h_i = step * max(1, |x_i|): for x^3 the central difference is 3 x^2 + h^2, so h shows in the result."""
    jac = numerical_jacobian(lambda x: x ** 3, [0.5, -10.0], step=0.1)
    # x0 = 0.5: h = 0.1 -> 0.75 + 0.01;  x1 = -10: h = 1 -> 300 + 1
    np.testing.assert_allclose(jac, [[0.76, 0.0], [0.0, 301.0]], rtol=1e-11, atol=1e-11)


# =========================================================================== EL NDOB: construction
def test_ndob_refusals_name_the_problem():
    """Each refused parameter gives its own message (the node prints it)."""
    model = arm()
    both = r'^give exactly one of X \(matrix\) or alpha \(X = alpha\^-1 I\)$'
    for kw in (dict(), dict(X=np.eye(2), alpha=1.0)):
        with pytest.raises(ValueError, match=both):
            EulerLagrangeNDOB(model, **kw)
    for alpha, shown in ((0.0, '0.0'), (-1.0, '-1.0'), (math.nan, 'nan'), (math.inf, 'inf')):
        with pytest.raises(ValueError, match=rf'^NDOB alpha must be > 0, got {shown}$'):
            EulerLagrangeNDOB(model, alpha=alpha)
    for X, shape in ((np.eye(3), r'\(3, 3\)'), ([1.0, 2.0, 3.0], r'\(3,\)'), ([[1.0, 2.0, 3.0]], r'\(1, 3\)')):
        with pytest.raises(ValueError, match=rf'^NDOB X must be a scalar, 2 diagonal values or an 2x2 matrix, '
                                             rf'got shape {shape}$'):
            EulerLagrangeNDOB(model, X=X)
    for X in ([[1.0, math.nan], [math.nan, 1.0]], [[math.inf, 0.0], [0.0, 1.0]], [1.0, -math.inf]):
        with pytest.raises(ValueError, match=r'^NDOB X is not finite$'):
            EulerLagrangeNDOB(model, X=X)
    for X in ([[1.0, 0.2], [0.0, 1.0]], [[1.0, 0.2], [0.1, 1.0]]):
        with pytest.raises(ValueError, match=r'^NDOB X must be symmetric$'):
            EulerLagrangeNDOB(model, X=X)
    for X, smallest in (([[1.0, 2.0], [2.0, 1.0]], '-1'), ([1.0, 0.0], '0'), (-0.5, '-0.5')):
        with pytest.raises(ValueError, match=rf'^NDOB X must be positive definite \(smallest eigenvalue {smallest}\)$'):
            EulerLagrangeNDOB(model, X=X)
    with pytest.raises(ValueError, match=r'^observer bound must be > 0 \(inf = no clamp\), got 0\.0$'):
        EulerLagrangeNDOB(model, alpha=1.0, bound=0.0)
    with pytest.raises(ValueError, match=r'^observer bound must be > 0 \(inf = no clamp\), got \[1\.0, 0\.0\]$'):
        EulerLagrangeNDOB(model, alpha=1.0, bound=[1.0, 0.0])
    for bound in (-1.0, math.nan, [math.nan, 1.0], -math.inf):
        with pytest.raises(ValueError, match=r'^observer bound must be > 0 \(inf = no clamp\), got '):
            EulerLagrangeNDOB(model, alpha=1.0, bound=bound)


def test_ndob_accepted_forms_of_x_and_alpha():
    """X as a scalar (X = x I), 2 diagonal values, 4 values row by row, or a 2x2 matrix; alpha gives X = alpha^-1 I.
    P = X^-1 is the momentum gain of p(qd) = X^-1 qd (33)."""
    model = arm()
    m = [[0.5, 0.1], [0.1, 0.25]]
    for X, expect in ((0.5, 0.5 * np.eye(2)), ([0.5, 0.25], np.diag([0.5, 0.25])), ([0.5, 0.1, 0.1, 0.25], m),
                      (m, m), (2, 2.0 * np.eye(2)), (np.array([[0.6]]).reshape(()), 0.6 * np.eye(2))):
        obs = EulerLagrangeNDOB(model, X=X)
        np.testing.assert_array_equal(obs.X, expect)
        np.testing.assert_allclose(obs.P @ np.asarray(expect, float), np.eye(2), rtol=0, atol=1e-14)
        np.testing.assert_allclose(obs.p(QD), np.linalg.solve(np.asarray(expect, float), QD), rtol=1e-13)
    for alpha in (4.0, 4):
        obs = EulerLagrangeNDOB(model, alpha=alpha)
        np.testing.assert_array_equal(obs.X, 0.25 * np.eye(2))
        np.testing.assert_allclose(obs.P, 4.0 * np.eye(2), rtol=1e-15)
    # eigenvalue 0.5 < 1 is positive definite too; a small X (large gain) is fine
    EulerLagrangeNDOB(model, X=[0.5, 1e-3])


def test_ndob_symmetry_tolerance_is_1e_12_relative_with_a_floor_at_scale_1():
    """X counts as symmetric when |X - X^T| <= 1e-12 max(1, max|X|) (round-off of a matrix read from YAML)."""
    model = arm()
    for scale in (1e-3, 1.0, 1000.0):
        tol = 1e-12 * max(1.0, scale)
        EulerLagrangeNDOB(model, X=[[scale, 0.5 * tol], [0.0, scale]])                 # inside the tolerance
        with pytest.raises(ValueError, match=r'^NDOB X must be symmetric$'):
            EulerLagrangeNDOB(model, X=[[scale, 2.0 * tol], [0.0, scale]])


def test_ndob_gain_is_xinv_minv_and_p_is_xinv_qd():
    """(32)-(33) with a general X: L_d(q) = X^-1 M^-1(q), p(qd) = X^-1 qd; the observer's model terms are M and N."""
    model = arm()
    X = np.array([[0.5, 0.1], [0.1, 0.3]])
    obs = EulerLagrangeNDOB(model, X=X)
    np.testing.assert_allclose(obs.gain(Q), np.linalg.inv(model.mass_matrix(Q) @ X), rtol=1e-12)
    np.testing.assert_array_equal(obs.inertia(Q), model.mass_matrix(Q))
    np.testing.assert_array_equal(obs.residual_terms(Q, QD), model.nonlinear_effects(Q, QD))


# =========================================================================== shared core: state, estimate, bound
def test_fresh_observer_state_and_estimate_before_reset():
    """Before reset z = 0 (estimate = p(qd)), nothing saturated or counted, not initialized."""
    obs = EulerLagrangeNDOB(arm(), alpha=2.0)
    assert obs.dof == 2 and isinstance(obs.dof, int)
    assert obs.initialized is False and obs.saturated is False
    assert obs.saturation_count == 0 and obs.substeps_total == 0
    np.testing.assert_array_equal(obs.z, [0.0, 0.0])
    np.testing.assert_array_equal(obs.bound, [math.inf, math.inf])
    np.testing.assert_allclose(obs.estimate([0.1, -0.2]), [0.2, -0.4], rtol=1e-15)


def test_reset_sets_the_estimate_and_clears_saturation():
    """reset(q, qd, estimate) makes tau_hat = estimate at qd (0 by default), marks initialized, clears saturated."""
    obs = EulerLagrangeNDOB(arm(), alpha=2.0, bound=1.0)
    obs.reset(Q, QD)
    assert obs.initialized is True and obs.saturated is False
    np.testing.assert_allclose(obs.estimate(QD), [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(obs.z, -2.0 * QD, rtol=1e-15)
    obs.reset(Q, QD, estimate=[3.0, 0.2])
    np.testing.assert_allclose(obs.estimate(QD), [1.0, 0.2], rtol=1e-14)
    assert obs.saturated is True
    obs.reset(Q, QD, estimate=[0.3, -0.4])
    assert obs.saturated is False and obs.initialized is True
    np.testing.assert_allclose(obs.estimate(QD), [0.3, -0.4], rtol=1e-14)
    # the estimate then moves with p(qd) = alpha qd
    np.testing.assert_allclose(obs.estimate(QD + [0.1, 0.05]), [0.5, -0.3], rtol=1e-13)


def test_bound_clamps_per_joint_counts_and_keeps_z_consistent():
    """tau_hat is clamped to +/- bound per joint; saturated says whether this estimate was clamped;
    saturation_count counts clamped estimates; anti-windup: z follows the clamped estimate."""
    obs = EulerLagrangeNDOB(arm(), alpha=2.0, bound=[1.0, 0.5])
    np.testing.assert_array_equal(obs.bound, [1.0, 0.5])
    obs.reset(Q, QD, estimate=[0.3, -2.0])                    # only joint 2 outside
    np.testing.assert_allclose(obs.estimate(QD), [0.3, -0.5], rtol=1e-14)
    assert obs.saturated is True and obs.saturation_count == 1
    # anti-windup: z = clamped - p(qd), so the same qd gives the clamped value, not clamped again
    np.testing.assert_allclose(obs.z, np.array([0.3, -0.5]) - 2.0 * QD, rtol=1e-14)
    np.testing.assert_allclose(obs.estimate(QD), [0.3, -0.5], rtol=1e-14)
    assert obs.saturated is False and obs.saturation_count == 1
    # and a change of qd moves it from there: + alpha (qd2 - qd)
    np.testing.assert_allclose(obs.estimate(QD + [0.1, 0.2]), [0.5, -0.1], rtol=1e-13)
    assert obs.saturated is False
    obs.reset(Q, QD, estimate=[1.7, 0.9])                     # the upper side, both joints
    np.testing.assert_allclose(obs.estimate(QD), [1.0, 0.5], rtol=1e-14)
    assert obs.saturated is True and obs.saturation_count == 2
    obs.reset(Q, QD, estimate=[-1.7, -0.1])
    np.testing.assert_allclose(obs.estimate(QD), [-1.0, -0.1], rtol=1e-14)
    assert obs.saturation_count == 3


def test_scalar_bound_applies_to_every_joint():
    """A scalar bound is broadcast to all joints; a bound below 1 is allowed."""
    obs = EulerLagrangeNDOB(arm(), alpha=2.0, bound=0.25)
    np.testing.assert_array_equal(obs.bound, [0.25, 0.25])
    obs.reset(Q, QD, estimate=[-0.3, 0.3])
    np.testing.assert_array_equal(obs.estimate(QD), [-0.25, 0.25])


# =========================================================================== shared core: advance
def tau_hat_steps(tau_hat, gain_of, p_mat, n_of, q, qd, q1, qd1, tau, dt, n):
    """The module docstring's recursion over n equal Euler steps along the line between two samples:
    tau_hat[j+1] = tau_hat[j] - h K(q_j) tau_hat[j] + h K(q_j) (N(q_j, qd_j) - tau) + P (qd_{j+1} - qd_j)."""
    h = dt / n
    for j in range(n):
        a, b = j / n, (j + 1) / n
        qa, qda, qdb = q + a * (q1 - q), qd + a * (qd1 - qd), qd + b * (qd1 - qd)
        k = gain_of(qa)
        tau_hat = tau_hat - h * k @ tau_hat + h * k @ (n_of(qa, qda) - tau) + p_mat @ (qdb - qda)
    return tau_hat


def test_advance_with_non_positive_dt_does_nothing():
    """dt <= 0 (a repeated or out-of-order sample) leaves the estimate and the step count alone."""
    obs = EulerLagrangeNDOB(arm(), alpha=2.0)
    obs.reset(Q, QD, estimate=[0.3, -0.4])
    z0 = obs.z.copy()
    for dt in (0.0, -0.001):
        obs.advance(Q, QD, [1.0, 2.0], dt, Q + 0.01, QD + 0.1)
        np.testing.assert_array_equal(obs.z, z0)
        assert obs.substeps_total == 0


def test_ndob_one_step_is_the_docstring_recursion_and_counts_steps():
    """dt lambda_max(L_d) < 1: one Euler step, tau_hat[1] = (I - dt L) tau_hat[0] + dt L (N - tau) + P (qd1 - qd0);
    substeps_total accumulates over calls."""
    model = arm()
    obs = EulerLagrangeNDOB(model, alpha=3.0)
    est0, tau, dt = np.array([0.3, -0.4]), np.array([1.0, -0.5]), 1e-3
    obs.reset(Q, QD, estimate=est0)
    qd1 = QD + [0.02, -0.03]
    obs.advance(Q, QD, tau, dt, Q + dt * QD, qd1)
    L = 3.0 * np.linalg.inv(model.mass_matrix(Q))
    expect = est0 - dt * L @ est0 + dt * L @ (model.nonlinear_effects(Q, QD) - tau) + 3.0 * (qd1 - QD)
    np.testing.assert_allclose(obs.estimate(qd1), expect, rtol=1e-13, atol=1e-15)
    assert obs.substeps_total == 1
    obs.advance(Q, qd1, tau, dt)
    assert obs.substeps_total == 2


def test_ndob_late_sample_is_split_along_the_line_between_the_samples():
    """dt lambda_max = 2.08 on the PHANToM: 3 Euler steps with L_d and N at the states 0, 1/3, 2/3 of the way from
    (q, qd) to (q_next, qd_next); without qd_next (or q_next) the state is held over the interval."""
    model = PhantomOmniModel()
    alpha, dt = 0.8, 0.005
    q, qd = np.array([0.1, 0.9]), np.array([0.4, -0.6])
    q1, qd1 = q + [0.3, -0.5], qd + [-0.7, 0.9]
    tau, est0 = np.array([0.02, -0.05]), np.array([0.01, 0.03])
    lam = alpha / np.diag(model.mass_matrix(q)).min()         # L_d = alpha diag(1/m11, 1/alpha_6)
    assert 2.0 < dt * lam < 3.0
    gain_of = lambda qq: alpha * np.linalg.inv(model.mass_matrix(qq))
    p_mat = alpha * np.eye(2)

    obs = EulerLagrangeNDOB(model, alpha=alpha)
    obs.reset(q, qd, estimate=est0)
    obs.advance(q, qd, tau, dt, q1, qd1)
    assert obs.substeps_total == 3
    expect = tau_hat_steps(est0, gain_of, p_mat, model.nonlinear_effects, q, qd, q1, qd1, tau, dt, 3)
    np.testing.assert_allclose(obs.estimate(qd1), expect, rtol=1e-12, atol=1e-15)

    for nxt in (dict(), dict(q_next=q1), dict(qd_next=qd1)):
        held = EulerLagrangeNDOB(model, alpha=alpha)
        held.reset(q, qd, estimate=est0)
        held.advance(q, qd, tau, dt, **nxt)
        assert held.substeps_total == 3
        expect = tau_hat_steps(est0, gain_of, p_mat, model.nonlinear_effects, q, qd, q, qd, tau, dt, 3)
        np.testing.assert_allclose(held.estimate(qd), expect, rtol=1e-12, atol=1e-15)


def test_ndob_substeps_follow_the_largest_eigenvalue_of_xinv_minv():
    """The split uses lambda_max(X^-1 M^-1(q)) (real: the generalised symmetric problem X^-1 v = lambda M v)."""
    model = arm()
    X = np.array([[0.5, 0.1], [0.1, 0.3]])
    lam = eigh(np.linalg.inv(X), model.mass_matrix(Q), eigvals_only=True).max()
    for factor, n in ((0.9, 1), (1.5, 2), (2.7, 3), (4.2, 5)):
        obs = EulerLagrangeNDOB(model, X=X)
        obs.reset(Q, QD)
        obs.advance(Q, QD, [0.0, 0.0], factor / lam, Q, QD)
        assert obs.substeps_total == n, factor


def ldob_one_step(est0, J, ld, kt, n_q, u, qd0, qd1, dt):
    """Fig. 3's DOB discretised as documented: tau_hat[1] = (1 - dt L) tau_hat[0] + dt L (n - K_t u) + L J (qd1 - qd0)."""
    return (1 - dt * ld) * est0 + dt * ld * (n_q - kt * u) + ld * J * (qd1 - qd0)


@pytest.mark.parametrize('dt_lam,n', [(0.5, 1), (1.0, 1), (1.0000000000005, 1), (1.5, 2), (2.0, 2),
                                      (2.0000000000005, 2), (2.0001, 3)])
def test_number_of_euler_steps_is_ceil_dt_lambda_with_round_off_tolerance(dt_lam, n):
    """n = ceil(dt lambda_max) for dt lambda_max > 1, else 1; a product within 1e-12 above an integer does not add a
    step (LDOB: lambda_max = the largest cut-off, exactly)."""
    obs = LinearDisturbanceObserver([0.2, 0.3], [0.5, 1.0])
    obs.reset([0.0, 0.0], [0.0, 0.0])
    obs.advance([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], dt_lam, [0.0, 0.0], [0.0, 0.0])
    assert obs.substeps_total == n


# =========================================================================== linear DOBs
def test_ldob_refusals_name_the_problem():
    """Each refused LDOB parameter gives its own message; integer parameters (as YAML gives them) show as floats."""
    model = arm()
    with pytest.raises(ValueError, match=r'^LDOB inertia J must be > 0 per joint, got \[0\.\]$'):
        LinearDisturbanceObserver(0, 5.0)
    with pytest.raises(ValueError, match=r'^LDOB inertia J must be > 0 per joint, got \[ 1\. -2\.\]$'):
        LinearDisturbanceObserver([1, -2], 5.0)
    for J in (math.nan, [1.0, math.inf]):
        with pytest.raises(ValueError, match=r'^LDOB inertia J must be > 0 per joint, got \['):
            LinearDisturbanceObserver(J, 5.0)
    with pytest.raises(ValueError, match=r'^LDOB cut-off L_d must be > 0 per joint, got \[0\.\]$'):
        LinearDisturbanceObserver(1.0, 0)
    with pytest.raises(ValueError, match=r'^LDOB cut-off L_d must be > 0 per joint, got \[ 2\. -1\.\]$'):
        LinearDisturbanceObserver([1.0, 1.0], [2, -1])
    for ld in (math.nan, math.inf, [1.0, math.nan]):
        with pytest.raises(ValueError, match=r'^LDOB cut-off L_d must be > 0 per joint, got \['):
            LinearDisturbanceObserver([1.0, 1.0], ld)
    for kt, shown in ((0.0, '0.0'), (-1.0, '-1.0'), (math.nan, 'nan'), (math.inf, 'inf')):
        with pytest.raises(ValueError, match=rf'^LDOB torque constant must be > 0, got {shown}$'):
            LinearDisturbanceObserver(1.0, 5.0, torque_constant=kt)
    with pytest.raises(ValueError, match=r'^LDOB has 1 joints, its model 2$'):
        LinearDisturbanceObserver(1.0, 5.0, model=model)
    with pytest.raises(ValueError, match=r'^LDOB has 3 joints, its model 2$'):
        LinearDisturbanceObserver([1.0, 1.0, 1.0], 5.0, model=model)
    with pytest.raises(ValueError, match=r'^observer bound must be > 0 \(inf = no clamp\), got -1\.0$'):
        LinearDisturbanceObserver(1.0, 5.0, bound=-1.0)
    with pytest.raises(ValueError, match=r'^LDOB cut-off L_d must be > 0 per joint, got \[0\.\]$'):
        VelocityDisturbanceObserver(1.0, 0.0)


def test_ldob_structure_is_the_ndob_with_constant_inertia():
    """LDOB: M := diag(J), P = L_d J, gain K = P M^-1 = diag(L_d) (whatever q), p(qd) = L_d J qd."""
    obs = LinearDisturbanceObserver([0.8, 0.3], [15.0, 25.0])
    np.testing.assert_array_equal(obs.J, [0.8, 0.3])
    np.testing.assert_array_equal(obs.inertia(Q), np.diag([0.8, 0.3]))
    np.testing.assert_array_equal(obs.gain(Q), np.diag([15.0, 25.0]))
    np.testing.assert_allclose(obs.P @ np.linalg.inv(obs.inertia(Q)), obs.gain(Q), rtol=1e-14)
    np.testing.assert_allclose(obs.p(QD), [15.0 * 0.8 * 0.5, 25.0 * 0.3 * -0.8], rtol=1e-15)
    one = LinearDisturbanceObserver(2.0, [7.0])               # a scalar J is one joint
    assert one.dof == 1
    np.testing.assert_array_equal(one.gain(0.0), [[7.0]])


def test_ldob_one_step_with_model_and_torque_constant():
    """One step of Fig. 3's DOB with n = N_nominal(q, qd) and tau = K_t u (dt L_d < 1)."""
    model = arm()
    J, ld, kt, dt = np.array([0.8, 0.3]), np.array([15.0, 25.0]), 2.0, 1e-3
    est0, u, qd1 = np.array([0.3, -0.4]), np.array([1.0, -0.5]), QD + [0.02, -0.03]
    obs = LinearDisturbanceObserver(J, ld, model=model, torque_constant=kt)
    obs.reset(Q, QD, estimate=est0)
    obs.advance(Q, QD, u, dt, Q + dt * QD, qd1)
    expect = ldob_one_step(est0, J, ld, kt, model.nonlinear_effects(Q, QD), u, QD, qd1, dt)
    np.testing.assert_allclose(obs.estimate(qd1), expect, rtol=1e-13)
    assert obs.substeps_total == 1


def test_ldob_late_sample_uses_the_next_state():
    """dt max(L_d) = 2.5: 3 steps along the line to (q_next, qd_next) with N(q_j, qd_j) and P qd_j; held without it."""
    model = arm()
    J, ld, kt, dt = np.array([0.8, 0.3]), np.array([15.0, 25.0]), 2.0, 0.1
    est0, u = np.array([0.3, -0.4]), np.array([1.0, -0.5])
    q1, qd1 = Q + [0.4, -0.3], QD + [1.2, -0.9]
    P = np.diag(ld * J)
    kmat = np.diag(ld)
    obs = LinearDisturbanceObserver(J, ld, model=model, torque_constant=kt)
    obs.reset(Q, QD, estimate=est0)
    obs.advance(Q, QD, u, dt, q1, qd1)
    assert obs.substeps_total == 3
    expect = tau_hat_steps(est0, lambda _q: kmat, P, model.nonlinear_effects, Q, QD, q1, qd1, kt * u, dt, 3)
    np.testing.assert_allclose(obs.estimate(qd1), expect, rtol=1e-12)
    for nxt in (dict(), dict(q_next=q1), dict(qd_next=qd1)):
        held = LinearDisturbanceObserver(J, ld, model=model, torque_constant=kt)
        held.reset(Q, QD, estimate=est0)
        held.advance(Q, QD, u, dt, **nxt)
        expect = tau_hat_steps(est0, lambda _q: kmat, P, model.nonlinear_effects, Q, QD, Q, QD, kt * u, dt, 3)
        np.testing.assert_allclose(held.estimate(QD), expect, rtol=1e-12)


def test_velocity_ldob_defaults_and_bound():
    """Ref. [60]'s DOB: K_tn = 1 unless given, no model unless given (n = 0), and the bound clamps its estimate."""
    J, g, dt = 0.05, 100.0, 1e-3
    obs = VelocityDisturbanceObserver(J, g)
    obs.reset([0.0], [0.2], estimate=[0.1])
    obs.advance([0.0], [0.2], [0.7], dt, [0.0002], [0.25])
    np.testing.assert_allclose(obs.estimate([0.25]), ldob_one_step(0.1, J, g, 1.0, 0.0, 0.7, 0.2, 0.25, dt), rtol=1e-13)
    b = VelocityDisturbanceObserver([J, J], g, bound=0.5)
    np.testing.assert_array_equal(b.bound, [0.5, 0.5])
    b.reset([0.0, 0.0], [0.0, 0.0], estimate=[0.8, -0.2])
    np.testing.assert_array_equal(b.estimate([0.0, 0.0]), [0.5, -0.2])
    assert b.saturated is True


# =========================================================================== no DOB
def test_no_observer_is_zero_and_never_saturates():
    """'none': tau_hat = 0 always; not saturated, nothing counted; initialized only after reset."""
    obs = NoDisturbanceObserver(2)
    assert obs.dof == 2 and obs.saturated is False and obs.saturation_count == 0 and obs.initialized is False
    obs.reset(Q, QD, estimate=[1.0, 2.0])
    assert obs.initialized is True
    obs.advance(Q, QD, [5.0, 5.0], 0.1, Q, QD)
    np.testing.assert_array_equal(obs.estimate(QD), [0.0, 0.0])
    assert obs.saturated is False and obs.saturation_count == 0


# =========================================================================== make_el_observer
def test_make_el_observer_ldob_defaults_and_parameters():
    """'ldob': cut-off 1 rad/s and K_t = 1 by default; the model (unless ldob_use_model=False), K_t and bound passed."""
    model = arm()
    J = np.array([0.8, 0.3])
    est0, u, dt, qd1 = np.array([0.3, -0.4]), np.array([1.0, -0.5]), 1e-3, QD + [0.02, -0.03]
    cases = [(dict(), np.ones(2), 1.0, model.nonlinear_effects(Q, QD)),
             (dict(ldob_cutoff=[15.0, 25.0], torque_constant=2.0), np.array([15.0, 25.0]), 2.0,
              model.nonlinear_effects(Q, QD)),
             (dict(ldob_cutoff=20.0, ldob_use_model=False), np.array([20.0, 20.0]), 1.0, np.zeros(2))]
    for kw, ld, kt, n_q in cases:
        obs = make_el_observer('ldob', model, ldob_inertia=J, **kw)
        assert type(obs) is LinearDisturbanceObserver
        np.testing.assert_array_equal(obs.gain(Q), np.diag(ld))
        obs.reset(Q, QD, estimate=est0)
        obs.advance(Q, QD, u, dt, Q, qd1)
        np.testing.assert_allclose(obs.estimate(qd1), ldob_one_step(est0, J, ld, kt, n_q, u, QD, qd1, dt),
                                   rtol=1e-13, err_msg=str(kw))
    obs = make_el_observer('ldob', model, ldob_inertia=J, bound=0.2)
    obs.reset(Q, QD, estimate=est0)
    np.testing.assert_allclose(obs.estimate(QD), [0.2, -0.2], rtol=1e-14)


def test_make_el_observer_velocity_ldob_defaults_and_parameters():
    """'velocity_ldob': g_reac = 100 rad/s and K_tn = 1 by default (the seed's), model unless ldob_use_model=False,
    K_tn and bound passed."""
    model = arm()
    J = np.array([0.05, 0.02])
    est0, u, dt, qd1 = np.array([0.3, -0.4]), np.array([1.0, -0.5]), 1e-3, QD + [0.02, -0.03]
    cases = [(dict(), 100.0, 1.0, model.nonlinear_effects(Q, QD)),
             (dict(g_reac=60.0, torque_constant=0.7), 60.0, 0.7, model.nonlinear_effects(Q, QD)),
             (dict(ldob_use_model=False), 100.0, 1.0, np.zeros(2))]
    for kw, g, kt, n_q in cases:
        obs = make_el_observer('velocity_ldob', model, velocity_inertia=J, **kw)
        assert type(obs) is VelocityDisturbanceObserver
        np.testing.assert_array_equal(obs.gain(Q), g * np.eye(2))
        obs.reset(Q, QD, estimate=est0)
        obs.advance(Q, QD, u, dt, Q, qd1)
        np.testing.assert_allclose(obs.estimate(qd1), ldob_one_step(est0, J, g, kt, n_q, u, QD, qd1, dt),
                                   rtol=1e-13, err_msg=str(kw))
    obs = make_el_observer('velocity_ldob', model, velocity_inertia=J, bound=[0.1, 1.0])
    obs.reset(Q, QD, estimate=est0)
    np.testing.assert_allclose(obs.estimate(QD), [0.1, -0.4], rtol=1e-14)


def test_make_el_observer_ndob_and_none_and_unknown():
    """'ndob' with alpha or X and the bound; 'none' of the model's size; an unknown kind names the choices."""
    model = arm()
    ndob = make_el_observer('ndob', model, alpha=4.0, bound=0.3)
    assert type(ndob) is EulerLagrangeNDOB
    np.testing.assert_allclose(ndob.gain(Q), 4.0 * np.linalg.inv(model.mass_matrix(Q)), rtol=1e-13)
    np.testing.assert_array_equal(ndob.bound, [0.3, 0.3])
    np.testing.assert_allclose(make_el_observer('ndob', model, X=[0.5, 0.25]).P, np.diag([2.0, 4.0]), rtol=1e-15)
    none = make_el_observer('none', model)
    assert type(none) is NoDisturbanceObserver and none.dof == 2
    with pytest.raises(ValueError, match=r"^unknown observer type 'dob1'; one of none, ldob, velocity_ldob, ndob$"):
        make_el_observer('dob1', model)
