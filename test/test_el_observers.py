"""Numerical checks of the seed-003 disturbance observers, computed-torque law and 4-channel teleoperation.

Every expected value below comes from the seed's equations (general NDOB (1)-(7), (15); EL NDOB (30)-(35);
Fig. 3 linear DOB; CTC (43)-(45) as corrected in controllers/ctc.py; teleoperation (61)-(70) with the
corrected (64)/(66) of controllers/teleop.py), not from running the code under test.
"""
import math

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from dob_control_ros.controllers.ctc import ComputedTorqueController, damping_torque
from dob_control_ros.controllers.teleop import FourChannelSide, derived_error_gains
from dob_control_ros.models.el import TwoLinkPlanarArm, cartesian_dynamics
from dob_control_ros.observers.el_dob import (EulerLagrangeNDOB, LinearDisturbanceObserver,
                                              NoDisturbanceObserver, NonlinearDisturbanceObserver,
                                              VelocityDisturbanceObserver, make_el_observer,
                                              numerical_jacobian)

ODE_TOL = dict(rtol=1e-10, atol=1e-12)


def arm():
    """The seed's slave arm (Fig. 13): point masses 1.5 kg, links 0.5 m."""
    return TwoLinkPlanarArm(1.5, 1.5, 0.5, 0.5)


def eig_range(model, qs):
    """(min lambda_min(M), max lambda_max(M)) over the configurations qs (nu_1, nu_2 of P1)."""
    w = np.array([np.linalg.eigvalsh(model.mass_matrix(q)) for q in qs])
    return w[:, 0].min(), w[:, -1].max()


def rk4_step(model, q, qd, tau_of_q, dt, substeps=4):
    """Plant M q'' + N = tau(q) over dt (tau_of_q: total joint torque incl. disturbance), classic RK4."""
    h = dt / substeps

    def f(q_, qd_):
        return qd_, model.forward_dynamics(q_, qd_, tau_of_q(q_))
    for _ in range(substeps):
        k1 = f(q, qd)
        k2 = f(q + h / 2 * k1[0], qd + h / 2 * k1[1])
        k3 = f(q + h / 2 * k2[0], qd + h / 2 * k2[1])
        k4 = f(q + h * k3[0], qd + h * k3[1])
        q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return q, qd


# =========================================================================== 1. general NDOB (2)
Q_REF = np.array([0.3, 1.4])        # q2 ~ 80 deg: M well conditioned, far from the singular q2 = 0
KP_PD, KD_PD = 20.0, 5.0


def el_state_form(model, X):
    """Eq. (29) state form of the EL model and p(x) = X^-1 qd (33) lifted to x = [q, qd]."""
    n = model.dof
    Xinv = np.linalg.inv(X)

    def f(x):
        q, qd = x[:n], x[n:]
        return np.r_[qd, np.linalg.solve(model.mass_matrix(q), -model.nonlinear_effects(q, qd))]

    def g(x):
        return np.vstack([np.zeros((n, n)), np.linalg.inv(model.mass_matrix(x[:n]))])

    def p(x):
        return Xinv @ x[n:]
    return f, g, p


def pd_torque(model, x):
    n = model.dof
    q, qd = x[:n], x[n:]
    return model.gravity(q) - KP_PD * (q - Q_REF) - KD_PD * qd


def test_general_ndob_gain_is_dp_dx_and_ld_g2_is_xinv_minv():
    model = arm()
    X = np.array([[0.5, 0.1], [0.1, 0.3]])            # a general symmetric positive definite X
    f, g, p = el_state_form(model, X)
    obs = NonlinearDisturbanceObserver(f, g, g, p)    # gain by central differences
    rng = np.random.default_rng(1)
    Xinv = np.linalg.inv(X)
    for _ in range(5):
        x = rng.normal(size=4)
        analytic = np.hstack([np.zeros((2, 2)), Xinv])                    # eq. (5): dp/dx = [0, X^-1]
        np.testing.assert_allclose(numerical_jacobian(p, x), analytic, atol=1e-8)
        np.testing.assert_allclose(obs.gain(x), analytic, atol=1e-8)
        # (32): L_d g2 = X^-1 M^-1(q)
        np.testing.assert_allclose(obs.gain(x) @ g(x), Xinv @ np.linalg.inv(model.mass_matrix(x[:2])),
                                   rtol=1e-7, atol=1e-9)
    # an analytic gain is used as given
    obs2 = NonlinearDisturbanceObserver(f, g, g, p, gain=lambda x: 2 * np.ones((2, 4)))
    np.testing.assert_array_equal(obs2.gain(np.zeros(4)), 2 * np.ones((2, 4)))


def simulate_general_ndob(model, alpha, d_of_t, T, x0, n_eval=1500):
    """Plant (1)/(29) under a PD law plus observer z (2), integrated jointly in continuous time."""
    X = np.eye(2) / alpha
    f, g, p = el_state_form(model, X)
    obs = NonlinearDisturbanceObserver(f, g, g, p)
    obs.reset(x0)                                    # d_hat(0) = 0

    def rhs(t, y):
        x, z = y[:4], y[4:]
        u = pd_torque(model, x)
        return np.r_[f(x) + g(x) @ (u + d_of_t(t)), obs.z_rate(x, u, z)]
    t_eval = np.linspace(0.0, T, n_eval)
    sol = solve_ivp(rhs, (0.0, T), np.r_[x0, obs.z], t_eval=t_eval, method='DOP853', **ODE_TOL)
    assert sol.success
    x, z = sol.y[:4].T, sol.y[4:].T
    d_hat = z + np.array([p(xi) for xi in x])
    e = d_hat - np.array([d_of_t(t) for t in sol.t])
    return sol.t, x, e


def test_general_ndob_constant_disturbance_decays_at_rate_alpha_over_nu2():
    model = arm()
    m0 = model.mass_matrix(Q_REF)
    w, v = np.linalg.eigh(m0)
    alpha = 4.0 * w[-1]                        # alpha = alpha_d nu_2 with alpha_d = 4 rad/s at Q_REF
    d = 0.5 * v[:, -1]                         # e_d(0) = -d along M's slow (largest-eigenvalue) direction
    x0 = np.r_[Q_REF + [0.05, -0.05], 0.0, 0.0]
    t, x, e = simulate_general_ndob(model, alpha, lambda _t: d, 1.5, x0)
    nu1, nu2 = eig_range(model, x[:, :2])
    en = np.linalg.norm(e, axis=1)
    e0 = en[0]
    assert e0 == pytest.approx(0.5, rel=1e-9)
    # (7)/(35): -e^T L_d g2 e = -alpha e^T M^-1 e <= -(alpha/nu2)|e|^2, and >= -(alpha/nu1)|e|^2
    upper = e0 * np.exp(-alpha / nu2 * t)
    lower = e0 * np.exp(-alpha / nu1 * t)
    assert np.all(en <= upper * (1 + 1e-6) + 1e-10)
    assert np.all(en >= lower * (1 - 1e-6) - 1e-10)
    # Not faster than predicted either: along M's slow direction the rate is alpha / lambda_max(M(q0))
    rate = -math.log(en[-1] / e0) / t[-1]
    assert rate == pytest.approx(alpha / w[-1], rel=0.05)
    assert en[-1] < 1e-2 * e0                  # and it really converged (6 time constants)


def test_general_ndob_time_varying_disturbance_error_within_eq15_bound():
    model = arm()
    alpha = 4.0 * np.linalg.eigvalsh(model.mass_matrix(Q_REF))[-1]
    amp, w = np.array([0.4, 0.3]), 3.0
    d_of_t = lambda t: amp * np.array([math.sin(w * t), math.cos(w * t)])
    sup_dd = w * amp.max()                     # sup |d'(t)|
    x0 = np.r_[Q_REF, 0.0, 0.0]
    T = 3.0
    t, x, e = simulate_general_ndob(model, alpha, d_of_t, T, x0)
    nu1, nu2 = eig_range(model, x[:, :2])
    ad = alpha / nu2
    en = np.linalg.norm(e, axis=1)
    # (15) with V = |e|^2/2: d|e|/dt <= -alpha_d |e| + |d'|
    bound = en[0] * np.exp(-ad * t) + sup_dd / ad * (1 - np.exp(-ad * t))
    assert np.all(en <= bound * (1 + 1e-6) + 1e-10)
    # ... and the bound is not vacuous: quasi-statically e ~ -(alpha M^-1)^-1 d', |e| >= nu1 |d'| / alpha
    late = t > T / 2
    dd_late = np.array([np.linalg.norm(amp * w * np.array([math.cos(w * s), -math.sin(w * s)])) for s in t[late]])
    assert en[late].max() >= 0.8 * nu1 / alpha * dd_late.max()
    assert en[late].max() <= sup_dd / ad


# =========================================================================== 2. EL NDOB, discrete
DT = 1e-3


def run_el_observer(obs, model, d_of_t, T, q0, kp=50.0, kd=15.0, feedback=False, dt=DT, callback=None):
    """PD + gravity law about Q_REF on the true plant (RK4), observer sampled every dt; returns arrays."""
    q, qd = np.array(q0, float), np.zeros(model.dof)
    obs.reset(q, qd)
    ts, ests, ds = [], [], []
    for k in range(int(round(T / dt))):
        t = k * dt
        est = obs.estimate(qd)
        tau = model.gravity(q) - kp * (q - Q_REF) - kd * qd - (est if feedback else 0.0)
        d = d_of_t(t)
        q1, qd1 = rk4_step(model, q, qd, lambda _q: tau + d, dt)
        obs.advance(q, qd, tau, dt, q1, qd1)
        ts.append(t)
        ests.append(est)
        ds.append(d)
        if callback is not None:
            callback(obs)
        q, qd = q1, qd1
    return np.array(ts), np.array(ests), np.array(ds), q, qd


def alpha_for(model, q, dt_lambda, dt=DT):
    """alpha with dt lambda_max(L_d(q)) = dt_lambda, L_d = alpha M^-1 (32) with X = alpha^-1 I."""
    return dt_lambda / dt * np.linalg.eigvalsh(model.mass_matrix(q))[0]


@pytest.mark.parametrize('dt_lambda,feedback', [(0.05, False), (0.6, False), (1.5, False), (0.6, True)])
def test_el_ndob_constant_disturbance_converges_exactly(dt_lambda, feedback):
    model = arm()
    d = np.array([0.4, -0.25])
    # the settled configuration of the PD loop (with or without compensation) sets lambda_max(L_d)
    q_settle = Q_REF if feedback else Q_REF + d / 50.0
    obs = EulerLagrangeNDOB(model, alpha=alpha_for(model, q_settle, dt_lambda))
    lam = np.max(np.real(np.linalg.eigvals(obs.gain(q_settle))))
    assert DT * lam == pytest.approx(dt_lambda, rel=1e-9)
    t, est, _, q, qd = run_el_observer(obs, model, lambda _t: d, 4.0, Q_REF + [0.2, -0.3], feedback=feedback)
    assert np.all(np.isfinite(est))
    # Euler on z with p at the samples: the steady state is exactly tau_d (module docstring), any gain
    np.testing.assert_allclose(est[-1], d, atol=1e-7)
    np.testing.assert_allclose(obs.estimate(qd), d, atol=1e-7)
    if feedback:        # compensated: the arm returns to the reference despite d
        np.testing.assert_allclose(q, Q_REF, atol=1e-6)
    # the estimate really was wrong at first (starts at 0) and then tracked: error at 1 s is small
    assert np.linalg.norm(est[0] - d) == pytest.approx(np.linalg.norm(d))
    assert np.linalg.norm(est[t.searchsorted(1.0)] - d) < 0.05 * np.linalg.norm(d)
    # dt lambda > 1 is split into Euler substeps with dt lambda <= 1 (2 once settled at dt lambda = 1.5)
    if dt_lambda < 1.0:
        assert obs.substeps_total == len(t)
    else:
        assert 2 * len(t) <= obs.substeps_total <= 2 * len(t) + 200


def test_el_ndob_transient_matches_continuous_error_dynamics():
    """Sampled at dt lambda_max = 0.05 the error follows the continuous (34): e' = -alpha M^-1(q) e, i.e.
    e(t) = expm(-alpha M^-1 t) e(0) with the arm held (stiff PD) at q* = Q_REF + tau_d / K_p."""
    model = arm()
    d = np.array([0.4, -0.25])
    alpha = alpha_for(model, Q_REF, 0.05)
    obs = EulerLagrangeNDOB(model, alpha=alpha)
    t, est, _, _, _ = run_el_observer(obs, model, lambda _t: d, 0.3, Q_REF, kp=200.0, kd=40.0)
    e0 = est[0] - d
    a = alpha * np.linalg.inv(model.mass_matrix(Q_REF + d / 200.0))
    pred = np.array([expm(-a * s) @ e0 for s in t])
    err = np.linalg.norm(est - d - pred, axis=1)
    assert err.max() < 0.02 * np.linalg.norm(e0)                 # measured 0.8 %
    # the two rates of (35) really differ (M's eigenvalues ~7x apart): the check is not trivial
    i = t.searchsorted(0.1)
    assert 0.2 < np.linalg.norm(est[i] - d) / np.linalg.norm(e0) < 0.4


def test_el_ndob_late_sample_matches_ten_normal_advances():
    model = arm()
    alpha = alpha_for(model, Q_REF, 0.6)
    q, qd = Q_REF + [0.1, -0.2], np.array([0.5, -0.8])
    d = np.array([0.3, 0.2])
    tau = model.gravity(q) + np.array([0.4, -0.1])           # held over the 10 periods
    traj = [(q, qd)]
    for _ in range(10):
        traj.append(rk4_step(model, *traj[-1], lambda _q: tau + d, DT, substeps=8))
    est0 = d + np.array([0.2, -0.15])                       # an estimate not yet converged

    a = EulerLagrangeNDOB(model, alpha=alpha)
    a.reset(q, qd, estimate=est0)
    for k in range(10):
        a.advance(*traj[k], tau, DT, *traj[k + 1])
    b = EulerLagrangeNDOB(model, alpha=alpha)
    b.reset(q, qd, estimate=est0)
    b.advance(q, qd, tau, 10 * DT, *traj[10])
    c = EulerLagrangeNDOB(model, alpha=alpha)                 # late sample without the next state
    c.reset(q, qd, estimate=est0)
    c.advance(q, qd, tau, 10 * DT)

    lam0 = np.max(np.real(np.linalg.eigvals(a.gain(q))))
    assert a.substeps_total == 10
    assert DT * lam0 < 1.0 and b.substeps_total == math.ceil(10 * DT * lam0) > 1
    qd10 = traj[10][1]
    ea, eb, ec = a.estimate(qd10), b.estimate(qd10), c.estimate(qd10)
    moved = np.linalg.norm(ea - est0)
    assert moved > 0.1                                       # the estimate changed a lot over the gap
    # one long advance ends within 10 % of the change the ten short ones made (measured: 4.9 %; both are
    # Euler, the long one with 6 substeps at dt lambda = 0.89 instead of 10 at 0.71) ...
    assert np.linalg.norm(eb - ea) < 0.1 * moved
    # ... while holding the state over the gap (no next sample) is off by more than the whole change
    assert np.linalg.norm(ec - ea) > moved


def test_el_ndob_saturation_and_anti_windup():
    model = arm()
    alpha = alpha_for(model, Q_REF, 0.02)                     # slow observer: 50 samples fast time constant
    bound = 0.4
    d_big = np.array([5.0, -5.0])
    t_drop = 1.5
    d_of_t = lambda t: d_big if t < t_drop else np.zeros(2)
    obs = EulerLagrangeNDOB(model, alpha=alpha, bound=bound)
    free = EulerLagrangeNDOB(model, alpha=alpha)               # same observer without a bound
    sat_flags = []
    free_est = []
    # run both on the same plant data (open loop on the estimate, so the plant is the same)
    q, qd = Q_REF.copy(), np.zeros(2)
    obs.reset(q, qd)
    free.reset(q, qd)
    ests = []
    T = 3.0
    n = int(round(T / DT))
    for k in range(n):
        t = k * DT
        e = obs.estimate(qd)
        sat_flags.append(obs.saturated)
        ests.append(e)
        free_est.append(free.estimate(qd))
        tau = model.gravity(q) - 200.0 * (q - Q_REF) - 40.0 * qd
        dd = d_of_t(t)
        q1, qd1 = rk4_step(model, q, qd, lambda _q: tau + dd, DT, substeps=2)
        obs.advance(q, qd, tau, DT, q1, qd1)
        free.advance(q, qd, tau, DT, q1, qd1)
        q, qd = q1, qd1
    t = np.arange(n) * DT
    ests, free_est, sat_flags = np.array(ests), np.array(free_est), np.array(sat_flags)
    assert np.all(np.abs(ests) <= bound + 1e-15)
    k_pre = t.searchsorted(t_drop) - 1
    np.testing.assert_allclose(ests[k_pre], [bound, -bound])
    assert sat_flags[k_pre]
    assert obs.saturation_count == sat_flags.sum() > 0.5 * k_pre
    # time to leave the bound after the drop: with anti-windup vs. a clamp of the unbounded estimate
    after = t >= t_drop

    def leave_time(est):
        inside = np.all(np.abs(est) < bound - 1e-9, axis=1) & after
        return t[np.argmax(inside)] - t_drop
    tau_slow = np.linalg.eigvalsh(model.mass_matrix(Q_REF))[-1] / alpha
    t_aw = leave_time(ests)
    t_windup = leave_time(np.clip(free_est, -bound, bound))
    assert t_windup > tau_slow                      # unwinding from |5| down to 0.4 is slow ...
    assert t_aw < 0.1 * tau_slow                    # ... anti-windup leaves the bound at once
    assert not sat_flags[-1]
    assert np.all(np.abs(ests[-1]) < 0.05)          # and then decays to the new disturbance (0)


def test_el_ndob_rejects_bad_parameters():
    model = arm()
    bad = [dict(alpha=0.0), dict(alpha=-1.0), dict(alpha=float('nan')), dict(alpha=float('inf')),
           dict(X=[[1.0, 0.2], [0.0, 1.0]]),                     # not symmetric
           dict(X=[[1.0, 2.0], [2.0, 1.0]]),                     # symmetric, indefinite
           dict(X=np.eye(3)),                                    # wrong size
           dict(X=[1.0, 2.0, 3.0]),
           dict(X=[[1.0, float('nan')], [float('nan'), 1.0]]),
           dict(X=np.eye(2), alpha=1.0), dict(),                 # both / neither
           dict(alpha=1.0, bound=0.0), dict(alpha=1.0, bound=-1.0), dict(alpha=1.0, bound=float('nan')),
           dict(alpha=1.0, bound=[1.0, 0.0])]
    for kw in bad:
        with pytest.raises(ValueError):
            EulerLagrangeNDOB(model, **kw)
    # accepted forms of X: scalar, diagonal, matrix; X = alpha^-1 I is the scalar case
    for X in (0.5, [0.5, 0.25], [[0.5, 0.1], [0.1, 0.25]]):
        EulerLagrangeNDOB(model, X=X)
    np.testing.assert_allclose(EulerLagrangeNDOB(model, alpha=4.0).P, 4.0 * np.eye(2))


# =========================================================================== 3. linear DOBs
J1 = 0.05


def d_scalar(t):
    return 0.3 + 0.5 * math.sin(3.0 * t) + 0.2 * math.cos(11.0 * t)


def d_scalar_integral(t0, t1):
    F = lambda t: 0.3 * t - 0.5 / 3.0 * math.cos(3.0 * t) + 0.2 / 11.0 * math.sin(11.0 * t)
    return F(t1) - F(t0)


def run_single_joint(obs, T, dt, kt=1.0):
    """Exact plant J qd' = kt u + d(t) (u held, d integrated in closed form); returns t, est, u."""
    q, qd = np.zeros(1), np.zeros(1)
    obs.reset(q, qd)
    ts, ests, us = [], [], []
    for k in range(int(round(T / dt))):
        t = k * dt
        est = obs.estimate(qd)
        u = np.array([(-2.0 * q[0] - 0.5 * qd[0] + 0.4 * math.sin(7.0 * t)) / kt])   # an arbitrary command
        qd1 = qd + (dt * kt * u + d_scalar_integral(t, t + dt)) / J1
        q1 = q + dt * 0.5 * (qd + qd1)
        obs.advance(q, qd, u, dt, q1, qd1)
        ts.append(t)
        ests.append(est[0])
        us.append(u[0])
        q, qd = q1, qd1
    return np.array(ts), np.array(ests), np.array(us)


def exact_euler_recursion(ld, dt, n):
    """tau_hat[k+1] = (1 - dt L) tau_hat[k] + L int_k^{k+1} d: Fig. 3's DOB discretised like the code,
    whatever the torque (the plant's J qd step cancels it)."""
    out = np.zeros(n)
    for k in range(n - 1):
        out[k + 1] = (1 - dt * ld) * out[k] + ld * d_scalar_integral(k * dt, (k + 1) * dt)
    return out


def test_ldob_is_first_order_filter_of_the_disturbance():
    ld, dt, T = 20.0, 1e-3, 2.0
    t, est, _ = run_single_joint(LinearDisturbanceObserver(J1, ld), T, dt)
    np.testing.assert_allclose(est, exact_euler_recursion(ld, dt, len(t)), rtol=0, atol=1e-11)
    # continuous L/(s + L) d: Euler at dt L = 0.02 agrees to about dt L |d|
    _, y, _ = signal.lsim(([ld], [1.0, ld]), [d_scalar(s) for s in t], t)
    dmax = max(abs(d_scalar(s)) for s in t)
    assert np.abs(est - y).max() < 0.5 * dt * ld * dmax      # measured 0.1 dt L max|d|
    assert np.abs(est - y).max() > 1e-3 * dt * ld * dmax     # (it is Euler, not exact)


def test_velocity_ldob_is_the_same_filter_with_g_reac():
    g, dt, T, kt = 100.0, 1e-3, 1.0, 0.7
    vdob = VelocityDisturbanceObserver(J1, g, torque_constant=kt)
    t, est, _ = run_single_joint(vdob, T, dt, kt=kt)
    np.testing.assert_allclose(est, exact_euler_recursion(g, dt, len(t)), rtol=0, atol=1e-10)
    _, y, _ = signal.lsim(([g], [1.0, g]), [d_scalar(s) for s in t], t)
    dmax = max(abs(d_scalar(s)) for s in t)
    assert np.abs(est - y).max() < 0.5 * dt * g * dmax       # measured 0.1 dt g max|d|
    # identical to Fig. 3's DOB with J = J_n, L_d = g_reac, tau = K_tn I_ref
    t2, est2, _ = run_single_joint(LinearDisturbanceObserver(J1, g, torque_constant=kt), T, dt, kt=kt)
    np.testing.assert_array_equal(est, est2)


def test_ldob_torque_constant_scales_the_command():
    ld, dt = 20.0, 1e-3
    # plant driven by kt * u: the observer with torque_constant = kt and command u sees the true torque
    _, est_kt, _ = run_single_joint(LinearDisturbanceObserver(J1, ld, torque_constant=2.5), 0.5, dt, kt=2.5)
    np.testing.assert_allclose(est_kt, exact_euler_recursion(ld, dt, len(est_kt)), atol=1e-11)
    # with the wrong torque constant the estimate absorbs the torque error (kt - 1) u
    _, est_1, u = run_single_joint(LinearDisturbanceObserver(J1, ld, torque_constant=1.0), 0.5, dt, kt=2.5)
    assert np.abs(est_1 - est_kt).max() > 0.1 * np.abs(1.5 * u).max()


class ConstantInertia:
    """The arm's N(q, qd) with the inertia replaced by a constant diagonal J (for the NDOB)."""

    def __init__(self, model, J):
        self.model, self.J, self.dof = model, np.asarray(J, float), model.dof

    def mass_matrix(self, q):
        return np.diag(self.J)

    def nonlinear_effects(self, q, qd):
        return self.model.nonlinear_effects(q, qd)


def test_ldob_with_model_equals_constant_inertia_ndob_and_removes_n():
    model = arm()
    J, ld = np.array([0.8, 0.3]), np.array([15.0, 25.0])
    d = np.array([0.4, -0.25])
    ldob = LinearDisturbanceObserver(J, ld, model=model)
    ndob = EulerLagrangeNDOB(ConstantInertia(model, J), X=np.diag(1.0 / (ld * J)))
    nomodel = LinearDisturbanceObserver(J, ld)
    obs = [ldob, ndob, nomodel]
    q, qd = Q_REF + [0.2, -0.3], np.zeros(2)
    for o in obs:
        o.reset(q, qd)
    hist = []
    for k in range(3000):
        tau = model.gravity(q) - 200.0 * (q - Q_REF) - 40.0 * qd
        q1, qd1 = rk4_step(model, q, qd, lambda _q: tau + d, DT)
        for o in obs:
            o.advance(q, qd, tau, DT, q1, qd1)
        q, qd = q1, qd1
        hist.append([o.estimate(qd) for o in obs])
    hist = np.array(hist)
    np.testing.assert_allclose(hist[:, 0], hist[:, 1], rtol=1e-10, atol=1e-12)
    # at rest the model-based LDOB estimates tau_d; without the model gravity is lumped in: tau_d - G(q)
    np.testing.assert_allclose(hist[-1, 0], d, atol=1e-6)
    np.testing.assert_allclose(hist[-1, 2], d - model.gravity(q), atol=1e-6)
    assert np.linalg.norm(model.gravity(q)) > 1.0


def test_linear_dobs_reject_bad_parameters():
    model = arm()
    for args, kw in [((0.0, 1.0), {}), ((-1.0, 1.0), {}), ((float('nan'), 1.0), {}), (([1.0, 0.0], 1.0), {}),
                     ((1.0, 0.0), {}), ((1.0, -2.0), {}), (([1.0, 1.0], [1.0, 0.0]), {}),
                     ((1.0, 1.0), dict(torque_constant=0.0)),
                     ((1.0, 1.0), dict(model=model)),                       # 1 joint, 2-joint model
                     (([1.0, 1.0, 1.0], 1.0), dict(model=model)),
                     ((1.0, 1.0), dict(bound=0.0))]:
        with pytest.raises(ValueError):
            LinearDisturbanceObserver(*args, **kw)
    for args in ((0.0, 100.0), (1.0, 0.0), (1.0, -5.0)):
        with pytest.raises(ValueError):
            VelocityDisturbanceObserver(*args)
    with pytest.raises(ValueError):
        VelocityDisturbanceObserver([1.0], 100.0, model=model)
    LinearDisturbanceObserver([1.0, 1.0], 1.0, model=model)               # sizes agree: fine


# =========================================================================== 4. factory
def test_make_el_observer_builds_each_type_and_rejects_unknown():
    model = arm()
    o = make_el_observer('none', model)
    assert isinstance(o, NoDisturbanceObserver) and o.name == 'none'
    np.testing.assert_array_equal(o.estimate(np.ones(2)), np.zeros(2))
    o = make_el_observer('ndob', model, alpha=3.0)
    assert isinstance(o, EulerLagrangeNDOB) and o.name == 'ndob'
    np.testing.assert_allclose(o.P, 3.0 * np.eye(2))
    o = make_el_observer('ndob', model, X=[0.5, 0.25], bound=2.0)
    np.testing.assert_allclose(o.P, np.diag([2.0, 4.0]))
    np.testing.assert_allclose(o.bound, [2.0, 2.0])
    o = make_el_observer('ldob', model, ldob_inertia=[0.8, 0.3], ldob_cutoff=5.0)
    assert type(o) is LinearDisturbanceObserver and o.model is model
    np.testing.assert_allclose(o.P, np.diag([4.0, 1.5]))
    o = make_el_observer('ldob', model, ldob_inertia=[0.8, 0.3], ldob_use_model=False)
    assert o.model is None
    o = make_el_observer('velocity_ldob', model, velocity_inertia=[0.8, 0.3], g_reac=100.0, torque_constant=2.0)
    assert isinstance(o, VelocityDisturbanceObserver) and o.name == 'velocity_ldob'
    np.testing.assert_allclose(o.cutoff, [100.0, 100.0])
    assert o.kt == 2.0 and o.model is model
    with pytest.raises(ValueError, match='unknown observer type'):
        make_el_observer('kalman', model)
    with pytest.raises(ValueError):
        make_el_observer('ndob', model)                                   # neither alpha nor X


# =========================================================================== 5. computed torque
def ctc_closed_loop(ctc, model, q_r, d, tau_hat, T, q0, qd0, n_eval=400):
    """Continuous closed loop M q'' + N = tau + d with tau = CTC(q, qd, reference) (tau_hat fixed)."""
    def rhs(t, y):
        q, qd = y[:2], y[2:]
        qr, qdr, qddr = q_r(t)
        tau, _, _ = ctc.torque(q, qd, qr, qdr, qddr, tau_hat)
        return np.r_[qd, model.forward_dynamics(q, qd, tau + d)]
    t_eval = np.linspace(0.0, T, n_eval)
    sol = solve_ivp(rhs, (0.0, T), np.r_[q0, qd0], t_eval=t_eval, method='DOP853', **ODE_TOL)
    assert sol.success
    return sol.t, sol.y[:2].T, sol.y[2:].T


def sine_ref(t):
    a, w = np.array([0.4, 0.3]), np.array([2.0, 3.0])
    return (Q_REF + a * np.sin(w * t), a * w * np.cos(w * t), -a * w ** 2 * np.sin(w * t))


def test_ctc_acceleration_form_follows_linear_error_dynamics():
    model = arm()
    kp, kd = np.array([100.0, 64.0]), np.array([12.0, 6.0])       # under-damped, different per joint
    ctc = ComputedTorqueController(model, kp, kd, gain_space='acceleration')
    e0, ed0 = np.array([0.1, -0.05]), np.array([0.0, 0.2])
    qr0, qdr0, _ = sine_ref(0.0)
    t, q, qd = ctc_closed_loop(ctc, model, sine_ref, np.zeros(2), np.zeros(2), 2.0, qr0 + e0, qdr0 + ed0)
    e = q - np.array([sine_ref(s)[0] for s in t])
    # (44): e'' + K_d e' + K_p e = 0, per joint
    for j in range(2):
        A = np.array([[0.0, 1.0], [-kp[j], -kd[j]]])
        expected = np.array([(expm(A * s) @ [e0[j], ed0[j]])[0] for s in t])
        np.testing.assert_allclose(e[:, j], expected, atol=1e-7)
    assert np.abs(e[0]).max() == pytest.approx(0.1)


def test_ctc_forms_give_their_closed_loops_pointwise():
    model = arm()
    rng = np.random.default_rng(3)
    kp, kd = np.array([30.0, 20.0]), np.array([5.0, 4.0])
    acc = ComputedTorqueController(model, kp, kd, gain_space='acceleration')
    trq = ComputedTorqueController(model, kp, kd, gain_space='torque')
    for _ in range(10):
        q, qd, qr, qdr, qddr, d, tau_hat = (rng.normal(size=2) for _ in range(7))
        q[1] = abs(q[1]) + 0.3
        e, ed = q - qr, qd - qdr
        m = model.mass_matrix(q)
        tau, _, clamped = acc.torque(q, qd, qr, qdr, qddr, tau_hat)
        assert not clamped
        edd = model.forward_dynamics(q, qd, tau + d) - qddr
        # (45): e'' + K_d e' + K_p e = -M^-1 (tau_hat - tau_d)
        np.testing.assert_allclose(edd + kd * ed + kp * e, -np.linalg.solve(m, tau_hat - d), atol=1e-9)
        tau, _, _ = trq.torque(q, qd, qr, qdr, qddr, tau_hat)
        edd = model.forward_dynamics(q, qd, tau + d) - qddr
        # torque form: M e'' + K_d e' + K_p e = -(tau_hat - tau_d)
        np.testing.assert_allclose(m @ edd + kd * ed + kp * e, -(tau_hat - d), atol=1e-9)


def test_ctc_torque_form_steady_state_error_and_compensation():
    model = arm()
    kp, kd = np.array([60.0, 40.0]), np.array([10.0, 6.0])
    ctc = ComputedTorqueController(model, kp, kd, gain_space='torque')
    d = np.array([0.6, -0.4])
    ref = lambda t: (Q_REF, np.zeros(2), np.zeros(2))
    q0 = Q_REF + [0.1, 0.1]
    _, q, _ = ctc_closed_loop(ctc, model, ref, d, np.zeros(2), 4.0, q0, np.zeros(2))
    np.testing.assert_allclose(q[-1] - Q_REF, d / kp, rtol=1e-4)          # K_p e = tau_d
    _, q, _ = ctc_closed_loop(ctc, model, ref, d, d, 4.0, q0, np.zeros(2))
    np.testing.assert_allclose(q[-1], Q_REF, atol=1e-4 * np.abs(d / kp).max())


def test_ctc_torque_clamp():
    model = arm()
    ctc = ComputedTorqueController(model, 50.0, 10.0, gain_space='torque', torque_limit=[1.0, 0.5])
    q = Q_REF + [0.5, -0.5]
    tau, tau_n, clamped = ctc.torque(q, np.zeros(2), Q_REF, np.zeros(2), np.zeros(2), np.zeros(2))
    assert clamped
    np.testing.assert_allclose(tau_n, model.gravity(q) - 50.0 * (q - Q_REF))
    np.testing.assert_allclose(tau, np.clip(tau_n, [-1.0, -0.5], [1.0, 0.5]))
    assert np.abs(tau_n[0]) > 1.0
    # within the limits nothing is clamped and tau = tau_n - tau_hat (36)
    big = ComputedTorqueController(model, 50.0, 10.0, gain_space='torque', torque_limit=100.0)
    tau_hat = np.array([0.3, -0.2])
    tau, tau_n, clamped = big.torque(q, np.zeros(2), Q_REF, np.zeros(2), np.zeros(2), tau_hat)
    assert not clamped
    np.testing.assert_allclose(tau, tau_n - tau_hat)


def test_ctc_rejects_bad_gains_and_damping_torque():
    model = arm()
    for kw in [dict(kp=0.0, kd=1.0), dict(kp=-1.0, kd=1.0), dict(kp=1.0, kd=0.0),
               dict(kp=float('nan'), kd=1.0), dict(kp=1.0, kd=float('inf')), dict(kp=[1.0, 0.0], kd=1.0),
               dict(kp=[1.0, 2.0, 3.0], kd=1.0), dict(kp=1.0, kd=1.0, gain_space='joint'),
               dict(kp=1.0, kd=1.0, torque_limit=0.0), dict(kp=1.0, kd=1.0, torque_limit=float('nan'))]:
        with pytest.raises(ValueError):
            ComputedTorqueController(model, **kw)
    np.testing.assert_array_equal(damping_torque([float('nan'), 1.0], 0.5), np.zeros(2))
    np.testing.assert_array_equal(damping_torque([float('inf'), 1.0], 0.5), np.zeros(2))
    np.testing.assert_allclose(damping_torque([2.0, -1.0], [0.5, 0.1]), [-1.0, 0.1])
    np.testing.assert_allclose(damping_torque([4.0, -1.0], 0.5, torque_limit=1.5), [-1.5, 0.5])
    np.testing.assert_allclose(damping_torque([-4.0, 1.0], 0.5, torque_limit=1.5), [1.5, -0.5])   # both clip sides
    safe = damping_torque([np.nan, 1.0], 0.5)
    assert safe.shape == (2,) and safe.dtype == np.float64         # a torque vector, also for an unusable state
    # Each refusal names what is wrong (the node's message to the user is this text).
    for kw, text in ((dict(kp=[1.0, 2.0, 3.0], kd=1.0), '^CTC gain K_p has 3 values'),
                     (dict(kp=1.0, kd=[1.0, 0.0]), r'^CTC gain K_d must be > 0'),
                     (dict(kp=1.0, kd=1.0, torque_limit=[1.0, 2.0, 3.0]), '^torque limit has 3 values'),
                     (dict(kp=1.0, kd=1.0, gain_space='joint'), "^CTC gain_space must be one of .*'joint'")):
        with pytest.raises(ValueError, match=text):
            ComputedTorqueController(model, **kw)


def test_ctc_default_gain_space_is_the_acceleration_form():
    """The default is the corrected (43): tau_n = M (q_r'' - K_p e - K_d e') + N."""
    model = arm()
    ctc = ComputedTorqueController(model, [30.0, 20.0], [5.0, 4.0])
    assert ctc.gain_space == 'acceleration'
    q, qd, qr, qdr, qddr = np.array([0.2, 0.9]), np.array([0.1, -0.3]), np.array([0.1, 1.0]), np.zeros(2), np.ones(2)
    expect = model.mass_matrix(q) @ (qddr - [30.0, 20.0] * (q - qr) - [5.0, 4.0] * (qd - qdr)) + \
        model.nonlinear_effects(q, qd)
    np.testing.assert_allclose(ctc.nominal_torque(q, qd, qr, qdr, qddr), expect, rtol=1e-12)


# =========================================================================== 6. teleoperation
SEED_GAINS = dict(kv=50.0, kp=50.0, c_mf=1.0, c_sf=1.0, observer_gain=50.0, gamma=1.0)


def test_derived_error_gains():
    kv, kp = derived_error_gains(50.0, 50.0, 50.0, 50.0, 1.0, 1.0)
    assert kv == pytest.approx(50.0) and kp == pytest.approx(50.0)       # not the seed's stated 25
    # C_mf^-1 (63) + C_sf^-1 (64): K = (C_mf^-1 + C_sf^-1)^-1 (C_mf^-1 K_m + C_sf^-1 K_s)
    kv, kp = derived_error_gains(40.0, 20.0, 80.0, 60.0, 1.0, 3.0)
    assert kv == pytest.approx(0.75 * (40.0 + 80.0 / 3.0))
    assert kp == pytest.approx(0.75 * (20.0 + 60.0 / 3.0))


Q0_MASTER = np.radians([30.0, 60.0])


def teleop_sim(T, q0_slave, f_ds=np.zeros(2), dt=1e-3, **side_kw):
    """Sampled 4-channel loop: master (2.3 kg) and slave (1.5 kg) arms with perfect models, f_h = f_e = 0,
    no hand mass. Each tick: both sides compute their control from the samples (the other side's
    Cartesian acceleration is the one measured at the end of the previous period: a one-period delay),
    both plants are integrated with RK4 over the period, both NDOBs are advanced. f_ds: constant
    Cartesian disturbance force on the slave (joint torque J_s^T f_ds)."""
    master_m, slave_m = TwoLinkPlanarArm(2.3, 2.3, 0.5, 0.5), TwoLinkPlanarArm(1.5, 1.5, 0.5, 0.5)
    kw = dict(SEED_GAINS, **side_kw)
    ms, ss = FourChannelSide(master_m, 'master', **kw), FourChannelSide(slave_m, 'slave', **kw)
    qm, qdm, qs, qds = Q0_MASTER.copy(), np.zeros(2), np.asarray(q0_slave, float), np.zeros(2)
    acc_m, acc_s, zero = np.zeros(2), np.zeros(2), np.zeros(2)
    dist = lambda q: slave_m.jacobian(q).T @ f_ds
    rows, deltas, drives = [], [], []
    for k in range(int(round(T / dt))):
        xm, xdm = master_m.forward_kinematics(qm), master_m.jacobian(qm) @ qdm
        xs, xds = slave_m.forward_kinematics(qs), slave_m.jacobian(qs) @ qds
        # M_xs^-1 f_ds: the slave acceleration the disturbance causes
        delta = np.linalg.solve(cartesian_dynamics(slave_m, qs, qds)[0], f_ds)
        if k == 0:
            rows.append((0.0, *(xm - xs), *ss.f_hat, *ms.f_hat))
        deltas.append(delta)
        # the Psi^T s drives of (69)/(70): Psi_x = (C_mf^-1 + C_sf^-1)^-1 C_f^-1 M_x^-1 = M_x^-1 / 2 here
        s_err = (xdm - xds) + kw['gamma'] * (xm - xs)
        drives.append(np.r_[0.5 * np.linalg.solve(cartesian_dynamics(master_m, qm, qdm)[0], s_err),
                            -0.5 * np.linalg.solve(cartesian_dynamics(slave_m, qs, qds)[0], s_err)])
        cm = ms.control(qm, qdm, xs, xds, acc_s, zero, zero, dt)
        cs = ss.control(qs, qds, xm, xdm, acc_m, zero, zero, dt)
        qm1, qdm1 = rk4_step(master_m, qm, qdm, lambda _q: cm['tau'], dt, substeps=2)
        qs1, qds1 = rk4_step(slave_m, qs, qds, lambda q: cs['tau'] + dist(q), dt, substeps=2)
        qddm1 = master_m.forward_dynamics(qm1, qdm1, cm['tau'])
        qdds1 = slave_m.forward_dynamics(qs1, qds1, cs['tau'] + dist(qs1))
        # The NDOB evaluates M_x x'' + N_x at the period's end, so it gets the Cartesian force the held joint
        # torque exerts there, J^-T(q[k+1]) tau (cm['f'] is J^-T(q[k]) tau: with gravity torques of ~10 N m
        # that O(dt) mismatch biases f_hat by more than the Psi^T s terms checked below)
        fm1 = np.linalg.solve(master_m.jacobian(qm1).T, cm['tau'])
        fs1 = np.linalg.solve(slave_m.jacobian(qs1).T, cs['tau'])
        ms.observe(qm1, qdm1, qddm1, fm1, zero, zero, ms.last['dx'], ms.last['dxd'], dt)
        ss.observe(qs1, qds1, qdds1, fs1, zero, zero, ss.last['dx'], ss.last['dxd'], dt)
        qm, qdm, qs, qds = qm1, qdm1, qs1, qds1
        acc_m = master_m.jacobian_dot(qm, qdm) @ qdm + master_m.jacobian(qm) @ qddm1
        acc_s = slave_m.jacobian_dot(qs, qds) @ qds + slave_m.jacobian(qs) @ qdds1
        dx = master_m.forward_kinematics(qm) - slave_m.forward_kinematics(qs)
        rows.append(((k + 1) * dt, *dx, *ss.f_hat, *ms.f_hat))
        if not (np.all(np.isfinite(dx)) and np.abs(dx).max() < 1.0):
            break                                            # diverged
    out = np.array(rows)
    return dict(t=out[:, 0], dx=out[:, 1:3], f_hat_s=out[:, 3:5], f_hat_m=out[:, 5:7], delta=np.array(deltas),
                drive=np.array(drives))


@pytest.mark.parametrize('use_observer', [True, False])
def test_teleop_position_error_follows_derived_dynamics(use_observer):
    # K_v = K_p = 50 (65)-(66): poles of s^2 + 50 s + 50
    r_slow, r_fast = sorted(-np.roots([1.0, 50.0, 50.0]))
    assert r_slow == pytest.approx(1.0209, abs=1e-4)
    # The other side's acceleration goes through the module's 30 Hz signal filter (see the xfail below)
    res = teleop_sim(2.5, np.radians([35.0, 55.0]), signal_filter_hz=30.0, use_observer=use_observer)
    t, dx = res['t'], res['dx']
    assert t[-1] == pytest.approx(2.5)
    dx0 = dx[0]
    assert np.linalg.norm(dx0) > 0.03
    # whole trajectory (each Cartesian axis): dx(t) = dx0 (r_f e^{-r_s t} - r_s e^{-r_f t}) / (r_f - r_s).
    # Within 0.4 % of |dx0|; K_v = K_p = 25 would differ by 1.7 %, 100 by 0.9 %.
    early = t <= 1.0
    pred = np.outer((r_fast * np.exp(-r_slow * t) - r_slow * np.exp(-r_fast * t)) / (r_fast - r_slow), dx0)
    assert np.abs(dx[early] - pred[early]).max() < 4e-3 * np.abs(dx0).max()
    # slow pole: |dx(t2)| / |dx(t1)| = exp(-1.02 (t2 - t1)) once the fast mode is gone
    i1, i2 = t.searchsorted(1.0), t.searchsorted(2.5)
    n1, n2 = np.linalg.norm(dx[i1]), np.linalg.norm(dx[i2])
    rate = -math.log(n2 / n1) / (t[i2] - t[i1])
    assert rate == pytest.approx(r_slow, abs=3e-3)
    if not use_observer:
        assert np.all(res['f_hat_s'] == 0.0)
    else:
        # No disturbance and perfect models: the L [...] terms of (69)/(70) vanish and only the Psi^T s terms
        # drive the estimates, f_hat' = -L f_hat + Psi_xm^T s (master), - Psi_xs^T s (slave).
        L = SEED_GAINS['observer_gain']
        n = len(res['drive'])
        for key, cols in (('f_hat_m', slice(0, 2)), ('f_hat_s', slice(2, 4))):
            drive = res['drive'][:, cols]
            pred = np.zeros((n + 1, 2))
            for k in range(n):
                pred[k + 1] = pred[k] + 1e-3 * (-L * pred[k] + drive[k])
            got = res[key][:n + 1]
            scale = np.abs(pred).max()
            assert scale > 1e-5
            np.testing.assert_allclose(got, pred, rtol=0, atol=1e-3 * scale)      # measured 1e-5


def test_teleop_unfiltered_acceleration_channel_diverges_and_the_filter_fixes_it():
    """Why controllers/teleop.py filters the exchanged signals: sampled, the acceleration channel
    (x_m'' <- x_s''[k-1], x_s'' <- x_m''[k-1]) has a pole near z = -(1 + K_v dt) = -1.05 at 1 kHz and the
    pair diverges within ~0.25 s even without a hand mass; with the filter it converges. teleop_sim stops
    at |dx| > 1 m, before anything overflows: no exception is expected here."""
    raw = teleop_sim(0.5, np.radians([35.0, 55.0]), signal_filter_hz=0.0)
    assert raw['t'][-1] < 0.4                                      # stopped on divergence (measured 0.258 s)
    assert np.abs(raw['dx'][-1]).max() > 10.0 * np.abs(raw['dx'][0]).max()
    # The growth is the predicted oscillating pole: the tick-to-tick step of dx grows by ~1 + K_v dt = 1.05 per
    # tick in the linear phase (ticks 150-200; measured 1.037), not by an arbitrary blow-up.
    step = np.linalg.norm(np.diff(raw['dx'], axis=0), axis=1)
    growth = (step[200] / step[150]) ** (1.0 / 50)
    assert 1.02 < growth < 1.08, growth
    filt = teleop_sim(0.5, np.radians([35.0, 55.0]), signal_filter_hz=30.0)
    assert filt['t'][-1] == pytest.approx(0.5)
    assert np.all(np.isfinite(filt['dx']))
    assert np.abs(filt['dx']).max() <= np.abs(filt['dx'][0]).max() * 1.01


def test_teleop_slave_disturbance_offset_and_ndob_compensation():
    """A constant Cartesian force f_ds on the slave, robots starting together.

    Without the acceleration channel (the seed: acceptable for low-frequency transparency) the two PD
    laws add, dx'' + (K_mv + K_sv) dx' + (K_mp + K_sp) dx = -M_xs^-1 (f_ds - f_hat_s), so without the NDOB
    dx settles near -M_xs^-1 f_ds / 100. (With the acceleration channel and f_h = f_e = 0 nothing fixes
    the common-mode acceleration x_m'' + x_s'': the sampled loop integrates every slave-side residual
    into it, and the pair runs away; that is the architecture, not a bug.)"""
    f_ds = np.array([0.15, -0.1])
    T = 1.5
    off = teleop_sim(T, Q0_MASTER, f_ds=f_ds, use_acceleration_channel=False, use_observer=False)
    on = teleop_sim(T, Q0_MASTER, f_ds=f_ds, use_acceleration_channel=False, use_observer=True)
    assert off['t'][-1] == pytest.approx(T) and on['t'][-1] == pytest.approx(T)
    # No NDOB: dx is the response of 1/(s^2 + 100 s + 100) to -M_xs^-1 f_ds (sampled along the run; the
    # pair drifts together, so M_xs changes slowly). The slow pole (-1.01 rad/s) means dx is still
    # settling at T: compare the whole response, sampled input held over each period.
    t, delta = off['t'], off['delta']
    sysd = signal.cont2discrete((np.array([[0.0, 1.0], [-100.0, -100.0]]), np.array([[0.0], [1.0]]),
                                 np.array([[1.0, 0.0]]), np.array([[0.0]])), DT, method='zoh')
    n = len(delta)
    pred = np.column_stack([signal.dlsim(sysd, -delta[:, j], t=t[:n])[1][:, 0] for j in range(2)])
    # (measured 0.06 %; the gains K_v = K_p = 50 of the acceleration-channel loop would be off by 100 %)
    np.testing.assert_allclose(off['dx'][:n], pred, rtol=0, atol=5e-3 * np.abs(pred).max())
    assert np.linalg.norm(off['dx'][-1]) > 5e-4
    # with the NDOB the offset goes (almost) away and f_hat_s -> f_ds
    assert np.linalg.norm(on['dx'][-1]) < 0.05 * np.linalg.norm(off['dx'][-1])
    np.testing.assert_allclose(on['f_hat_s'][-1], f_ds, rtol=0, atol=0.01 * np.linalg.norm(f_ds))
    assert np.abs(on['f_hat_m'][-1]).max() < 0.02 * np.linalg.norm(f_ds)


def _random_two_link_state(rng):
    q = np.array([rng.uniform(-1.0, 1.0), rng.uniform(0.4, 2.2)])     # elbow away from the singularity q2 = 0
    return q, rng.normal(size=2)


def test_teleop_force_channels_give_the_closed_loops_63_64_pointwise():
    """The operator and environment forces (channels C2, C3, C5, C6) with the estimates in the loop: applied to
    the side's own (perfectly modelled) plant, the laws (61)/(62) must give the closed loops
        master (63):  x_m'' - x_s'' = -K_mv dx' - K_mp dx + C_mf (f_h - f_e) + M_xm^-1 (f_dm - f_dm_hat)
        slave  (64'): x_s'' - x_m'' =  K_sv dx' + K_sp dx + C_sf (f_h - f_e) + M_xs^-1 (f_ds - f_ds_hat)
    with the plants M_xm x_m'' + N_xm = f_m + f_h + f_dm and M_xs x_s'' + N_xs = f_s - f_e + f_ds (46)-(52).
    Every other test of the 4-channel law runs with f_h = f_e = 0; a sign slip on either force channel fails here."""
    rng = np.random.default_rng(11)
    gains = dict(kv=[40.0, 55.0], kp=[30.0, 45.0], c_mf=[1.5, 0.7], c_sf=[0.8, 1.2], observer_gain=50.0,
                 signal_filter_hz=0.0)          # 0: the exchanged signals pass unfiltered
    master_m, slave_m = TwoLinkPlanarArm(2.3, 2.3, 0.5, 0.5), TwoLinkPlanarArm(1.5, 1.5, 0.5, 0.5)
    kv, kp = np.array(gains['kv']), np.array(gains['kp'])
    for _ in range(10):
        (qm, qdm), (qs, qds) = _random_two_link_state(rng), _random_two_link_state(rng)
        f_h, f_e, f_dm, f_ds, fh_m, fh_s, acc_m, acc_s = (rng.normal(size=2) * 5.0 for _ in range(8))
        ms, ss = FourChannelSide(master_m, 'master', **gains), FourChannelSide(slave_m, 'slave', **gains)
        ms.reset(fh_m)
        ss.reset(fh_s)
        xm, xdm = master_m.forward_kinematics(qm), master_m.jacobian(qm) @ qdm
        xs, xds = slave_m.forward_kinematics(qs), slave_m.jacobian(qs) @ qds
        dx, dxd, df = xm - xs, xdm - xds, f_h - f_e
        cm = ms.control(qm, qdm, xs, xds, acc_s, f_h, f_e, 1e-3)
        cs = ss.control(qs, qds, xm, xdm, acc_m, f_h, f_e, 1e-3)
        # the plants: joint torque J^T (f + f_ext + f_d)
        jm, js = master_m.jacobian(qm), slave_m.jacobian(qs)
        qddm = master_m.forward_dynamics(qm, qdm, cm['tau'] + jm.T @ (f_h + f_dm))
        qdds = slave_m.forward_dynamics(qs, qds, cs['tau'] + js.T @ (-f_e + f_ds))
        xddm = master_m.jacobian_dot(qm, qdm) @ qdm + jm @ qddm
        xdds = slave_m.jacobian_dot(qs, qds) @ qds + js @ qdds
        mxm, mxs = cartesian_dynamics(master_m, qm, qdm)[0], cartesian_dynamics(slave_m, qs, qds)[0]
        np.testing.assert_allclose(
            xddm - acc_s, -kv * dxd - kp * dx + np.array(gains['c_mf']) * df + np.linalg.solve(mxm, f_dm - fh_m),
            rtol=0, atol=1e-8)
        np.testing.assert_allclose(
            xdds - acc_m, kv * dxd + kp * dx + np.array(gains['c_sf']) * df + np.linalg.solve(mxs, f_ds - fh_s),
            rtol=0, atol=1e-8)


def test_teleop_ndob_69_70_estimate_the_disturbance_with_operator_and_environment_forces():
    """(69)/(70) with f_h, f_e != 0: one Euler step from f_hat over dt must be
        f_hat + dt [-L f_hat + L f_d +- Psi_x^T s],  Psi_x = (C_mf^-1 + C_sf^-1)^-1 C_own^-1 M_x^-1 (67)/(68),
    because the measured M_x x'' + N_x - f_h - f_m (master) / + f_e - f_s (slave) is exactly the plant's f_d when
    x'' comes from the plant. A sign slip on f_h or f_e biases f_hat by 2 f_h (or 2 f_e) here."""
    rng = np.random.default_rng(12)
    c_mf, c_sf, L, gamma, dt = np.array([1.5, 0.7]), np.array([0.8, 1.2]), np.array([50.0, 30.0]), 2.0, 1e-3
    for role, model in (('master', TwoLinkPlanarArm(2.3, 2.3, 0.5, 0.5)), ('slave', TwoLinkPlanarArm(1.5, 1.5, 0.5, 0.5))):
        for _ in range(5):
            q, qd = _random_two_link_state(rng)
            f_h, f_e, f_d, f_hat0, f_ctrl, dx, dxd = (rng.normal(size=2) * 5.0 for _ in range(7))
            side = FourChannelSide(model, role, 50.0, 50.0, c_mf, c_sf, L, gamma=gamma, signal_filter_hz=0.0)
            side.reset(f_hat0)
            jac = model.jacobian(q)
            ext = f_h if role == 'master' else -f_e
            qdd = model.forward_dynamics(q, qd, jac.T @ (f_ctrl + ext + f_d))
            got = side.observe(q, qd, qdd, f_ctrl, f_h, f_e, dx, dxd, dt)
            mx = cartesian_dynamics(model, q, qd)[0]
            psi = np.diag(1.0 / (1.0 / c_mf + 1.0 / c_sf) / (c_mf if role == 'master' else c_sf)) @ np.linalg.inv(mx)
            s = dxd + gamma * dx
            expect = f_hat0 + dt * (-L * f_hat0 + L * f_d + (1.0 if role == 'master' else -1.0) * psi.T @ s)
            np.testing.assert_allclose(got, expect, rtol=0, atol=1e-9 * (1 + np.abs(expect).max()))


# =========================================================================== 7. the scenarios' designed gains
def _scenario_controller(scenario, node):
    from dob_control_ros.evaluation.params import flat_params
    from dob_control_ros.systems.euler_lagrange.schema import CTC_PARAMS, SinusoidReference, make_model, per_joint
    from dob_control_ros.runner import load_scenario
    cp = flat_params(load_scenario(scenario), node, CTC_PARAMS)
    model = make_model(cp)
    ref = SinusoidReference(*(per_joint(cp, k, model.dof) for k in (
        'reference.offsets', 'reference.amplitudes', 'reference.frequencies', 'reference.phases')))
    return cp, model, ref


def test_phantom_ndob_gain_is_the_designed_alpha_minv():
    """The PHANToM NDOB as the scenario builds it (systems/euler_lagrange/schema.py observer_from_params): L(q) = alpha M^-1(q) with
    alpha = alpha_d nu_2 (32), alpha_d = 100 1/s and nu_2 = max eig M(q_r(t)) over the reference (README: 0.0080
    kg m^2, 417 1/s on joint 3). nu_2 is recomputed here on a finer grid of the reference; a gain several times
    lower than designed (the NDOB then still beats no DOB by far) fails."""
    from dob_control_ros.systems.euler_lagrange.schema import observer_from_params
    cp, model, ref = _scenario_controller('el_phantom_ndob', 'phantom_controller')
    assert cp['observer.type'] == 'ndob' and cp['observer.alpha_d'] == 100.0
    period = 2 * math.pi / 2.5132741228718345
    nu2 = max(np.linalg.eigvalsh(model.mass_matrix(ref(t)[0])).max() for t in np.linspace(0, period, 4001))
    assert nu2 == pytest.approx(0.0080, abs=5e-5)
    obs = observer_from_params(cp, model, ref)
    for t in np.linspace(0, period, 7):
        q = ref(t)[0]
        np.testing.assert_allclose(obs.gain(q), 100.0 * nu2 * np.linalg.inv(model.mass_matrix(q)), rtol=1e-3)
    assert obs.gain(ref(0.0)[0])[1, 1] == pytest.approx(417.0, rel=0.01)


def test_el_ndob_matches_the_seed_reference_implementation():
    """EulerLagrangeNDOB against (30)-(33) written out in test/seed_references.py (L = alpha M^-1, p = alpha q'),
    on the PHANToM model with random states, torques and intervals (some long enough to be split into several
    Euler steps). Measured agreement ~1e-16; a wrong gain or sign differs by > 1e-3."""
    from dob_control_ros.models.el import PhantomOmniModel
    from seed_references import ElNdobReference
    model = PhantomOmniModel()
    alpha = 100.0 * 0.008
    obs, ref = EulerLagrangeNDOB(model, alpha=alpha), ElNdobReference(model, alpha)
    gen = np.random.default_rng(9)
    q, qd = np.array([0.1, 0.9]), np.array([0.2, -0.1])
    obs.reset(q, qd)
    ref.reset(qd)
    worst, seen = 0.0, []
    for k in range(400):
        dt = 0.001 * (5 if k % 50 == 49 else 1)            # dt lambda_max = 0.4, and 2.1: split in 3
        q1, qd1 = q + dt * qd, qd + gen.normal(size=2) * 0.05
        tau = gen.normal(size=2) * 0.05
        obs.advance(q, qd, tau, dt, q1, qd1)
        ref.advance(q, qd, tau, dt, q1, qd1)
        q, qd = q1, qd1
        e_obs, e_ref = obs.estimate(qd), ref.estimate(qd)
        worst = max(worst, float(np.max(np.abs(e_obs - e_ref))))
        seen.append(e_obs)
    assert np.ptp(np.array(seen), axis=0).min() > 1e-2
    assert worst <= 1e-9, worst
