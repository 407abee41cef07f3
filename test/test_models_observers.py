"""Derivation checks for the wheeled-robot kinematics and the two disturbance observers (seed 000)."""
import numpy as np
import pytest

from dob_control_ros.models import unicycle as uc
from dob_control_ros.models.disturbances import BandLimitedNoise, HarmonicDisturbance, SmoothSquareDisturbance
from dob_control_ros.observers.wmr_dob import (HarmonicDisturbanceObserver, UnknownDisturbanceObserver,
                                               _s_and_grad, make_wmr_observer)

RHO = 0.2
rng = np.random.default_rng(0)


def test_head_point_kinematics_match_axle_centre_model():
    # Axle centre c' = v [cos, sin] + d [cos, sin], theta' = w; head point p = c + rho [cos, sin].
    for _ in range(20):
        c0, th0 = rng.normal(size=2), rng.uniform(-np.pi, np.pi)
        v, w, d = rng.normal(size=3)
        h = 1e-6

        def head(t):
            th = th0 + w * t
            # exact axle path for constant (v + d, w)
            if abs(w) < 1e-12:
                c = c0 + (v + d) * t * np.array([np.cos(th0), np.sin(th0)])
            else:
                c = c0 + (v + d) / w * np.array([np.sin(th) - np.sin(th0), -np.cos(th) + np.cos(th0)])
            return np.r_[c + RHO * np.array([np.cos(th), np.sin(th)]), th]
        fd = (head(h) - head(-h)) / (2 * h)
        xi = head(0.0)
        np.testing.assert_allclose(uc.follower_rate(xi, [v, w], d, RHO), fd, atol=1e-7)
        np.testing.assert_allclose(uc.B1(xi[2], RHO) @ [v, w] + uc.B2(xi[2]) * d, fd, atol=1e-7)


def test_error_dynamics_match_finite_differences():
    for _ in range(20):
        xi_r, xi_f = rng.normal(size=3), rng.normal(size=3)
        u_r, u_f, d = rng.normal(size=2), rng.normal(size=2), rng.normal()
        h = 1e-6
        e = lambda s: uc.tracking_error(uc.leader_closed_form(xi_r, u_r, s),
                                        xi_f + s * uc.follower_rate(xi_f, u_f, d, RHO))
        (p1, t1), (p0, t0) = e(h), e(-h)
        p_dot, th_dot = uc.error_rate(*uc.tracking_error(xi_r, xi_f), u_r, u_f, RHO, d_v=d)
        np.testing.assert_allclose(p_dot, (p1 - p0) / (2 * h), atol=1e-6)
        assert th_dot == pytest.approx(uc.wrap_angle(t1 - t0) / (2 * h), abs=1e-6)


def test_leader_closed_form_matches_integration():
    xi0, u = np.array([0.3, -0.2, 0.4]), np.array([0.3, 0.1])
    x = xi0.copy()
    for _ in range(1000):
        x = uc.rk4_step(uc.leader_rate, x, 0.01, u)
    np.testing.assert_allclose(uc.leader_closed_form(xi0, u, 10.0)[:2], x[:2], atol=1e-9)
    np.testing.assert_allclose(uc.leader_closed_form(xi0, [0.3, 0.0], 2.0)[:2], xi0[:2] + 0.6 * np.array(
        [np.cos(0.4), np.sin(0.4)]), atol=1e-12)


def test_observer_gain_is_gradient_of_q_and_b2_projection_is_one():
    for _ in range(20):
        xi = rng.normal(size=3)
        s, grad = _s_and_grad(xi)
        h = 1e-6
        fd = np.array([(_s_and_grad(xi + h * e)[0] - _s_and_grad(xi - h * e)[0]) / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(grad, fd, atol=1e-8)
        assert grad @ uc.B2(xi[2]) == pytest.approx(1.0)          # l1 B2 = L1 (Appendix 1)
        u = rng.normal(size=2)
        assert grad @ uc.B1(xi[2], RHO) @ u == pytest.approx(u[0] + grad[2] * u[1])


def test_dob1_gain_bound_rejected():
    with pytest.raises(ValueError, match='2/delta = 40'):
        UnknownDisturbanceObserver(40.0, 0.05)
    with pytest.raises(ValueError, match='L1'):
        UnknownDisturbanceObserver(0.0, 0.05)
    assert UnknownDisturbanceObserver(39.9, 0.05).discrete_pole == pytest.approx(-0.995)


def test_dob1_error_decays_by_discrete_pole_for_constant_disturbance():
    # Straight motion (w = 0) makes q1 linear along the path, so the Euler error recursion
    # e[k+1] = (1 - delta L1) e[k] holds exactly (seed 000, "Some Risks").
    delta, L1, d = 0.05, 10.0, 0.25
    obs = UnknownDisturbanceObserver(L1, delta)
    xi = np.array([0.1, -0.3, 0.7])
    obs.reset(xi)
    u = np.array([0.4, 0.0])
    errors = []
    for _ in range(10):
        errors.append(d - obs.estimate(xi))
        obs.advance(xi, u, delta)
        xi = xi + delta * uc.follower_rate(xi, u, d, RHO)
    ratios = np.array(errors[1:]) / np.array(errors[:-1])
    np.testing.assert_allclose(ratios, 1 - delta * L1, rtol=1e-9)


def test_dob2_poles_and_discrete_stability():
    obs = HarmonicDisturbanceObserver([1.0, 2.0], 0.05, poles=[-2, -2.5, -3, -3.5])
    eig = np.sort(np.linalg.eigvals(obs.W - np.outer(obs.L, obs.C)).real)
    np.testing.assert_allclose(eig, [-3.5, -3, -2.5, -2], atol=1e-8)
    assert obs.spectral_radius < 1.0
    np.testing.assert_allclose(np.abs(np.linalg.eigvals(obs.error_matrix)), obs.spectral_radius, atol=0.2)
    # A gain whose Euler error matrix leaves the unit circle is refused.
    with pytest.raises(ValueError, match='spectral radius'):
        HarmonicDisturbanceObserver([1.0, 2.0], 0.05, poles=[-40, -41, -42, -43])
    with pytest.raises(ValueError, match='2 per frequency'):
        HarmonicDisturbanceObserver([1.0, 2.0], 0.05, poles=[-2, -3])
    with pytest.raises(ValueError, match='distinct'):
        HarmonicDisturbanceObserver([1.0, 1.0], 0.05, poles=[-2, -3, -4, -5])


def test_dob2_error_recursion_matches_error_matrix_for_straight_motion():
    # With w = 0 and the plant integrated by the same Euler step, e_d[k+1] = A_e e_d[k] + (d[k+1] - A_W d[k])
    # where A_W = I + delta W; check the A_e part with a constant-in-exosystem-Euler disturbance.
    delta = 0.05
    obs = HarmonicDisturbanceObserver([1.0, 2.0], delta, poles=[-2, -2.5, -3, -3.5])
    dvec = np.array([0.1, 0.2, -0.05, 0.1])
    xi = np.array([0.2, 0.1, -0.4])
    obs.reset(xi)
    u = np.array([0.3, 0.0])
    A_w = np.eye(4) + delta * obs.W
    for _ in range(5):
        e = dvec - obs.estimate_state(xi)
        obs.advance(xi, u, delta)
        xi = xi + delta * uc.follower_rate(xi, u, float(obs.C[0] @ dvec), RHO)
        dvec = A_w @ dvec
        np.testing.assert_allclose(dvec - obs.estimate_state(xi), obs.error_matrix @ e, atol=1e-12)


def _closed_loop_estimation_error(observer, disturbance, T=20.0, delta=0.05, sub=10):
    """Observer inside a simple feedback loop on the continuous (RK4) plant; RMS error, 2nd half."""
    xi = np.array([-0.5, -0.5, 0.3])
    ur, t, prev, errs = np.array([0.3, 0.1]), 0.0, None, []
    observer.reset(xi)
    for _ in range(int(T / delta)):
        if prev is not None:
            observer.advance(prev[0], prev[1], delta)
        dh = observer.estimate(xi)
        xr = uc.leader_closed_form(np.zeros(3), ur, t)
        pd = (uc.leader_closed_form(np.zeros(3), ur, t + delta)[:2] - xr[:2]) / delta + (xr[:2] - xi[:2])
        u = np.linalg.solve(uc.B1(xi[2], RHO)[:2], pd)
        u[0] -= dh
        errs.append(disturbance(t) - dh)
        prev = (xi.copy(), u)
        for j in range(sub):
            xi = uc.rk4_step(uc.follower_rate, xi, delta / sub, u, disturbance(t + (j + 0.5) * delta / sub), RHO)
        t += delta
    e = np.array(errs[len(errs) // 2:])
    return float(np.sqrt(np.mean(e ** 2)))


def test_dob2_tracks_harmonic_disturbance_within_5_percent_and_beats_dob1():
    dist = HarmonicDisturbance([0.2, 0.1], [1.0, 2.0], [0.0, 0.5])
    e2 = _closed_loop_estimation_error(make_wmr_observer('dob2', 0.05), dist)
    e1 = _closed_loop_estimation_error(make_wmr_observer('dob1', 0.05), dist)
    e0 = _closed_loop_estimation_error(make_wmr_observer('none', 0.05), dist)
    assert e2 / dist.bound < 0.05
    assert e2 < e1 < e0


def test_disturbance_signals_are_bounded_and_reproducible():
    n1, n2 = BandLimitedNoise(0.1, 0.5, 0.3, seed=3), BandLimitedNoise(0.1, 0.5, 0.3, seed=3)
    t = np.linspace(0, 60, 6001)
    a = np.array([n1(x) for x in t])
    b = np.array([n2(x) for x in t[::-1]])[::-1]   # asked in reverse order: same values
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a)) <= 0.3
    assert 0.05 < np.std(a) < 0.15
    sq = SmoothSquareDisturbance(0.15, 7.0)
    assert max(abs(sq(x)) for x in t) <= 0.15


@pytest.mark.parametrize('kind', ['dob1', 'dob2'])
def test_long_advance_after_a_stall_follows_the_path(kind):
    # Odometry 0.3 s late: one Euler step of 0.3 s would leave the stability region (DOB1:
    # 1 - 0.3 L1 = -2). The advance is split into steps <= delta along the path from xi to xi_next;
    # on a straight path (w = 0) that equals six normal ticks with the intermediate states.
    d, u = 0.15, np.array([0.3, 0.0])
    path = [np.array([2.0, 3.5, 0.3])]
    for _ in range(6):
        path.append(path[-1] + 0.05 * uc.follower_rate(path[-1], u, d, RHO))
    a, b = make_wmr_observer(kind, 0.05), make_wmr_observer(kind, 0.05)
    a.reset(path[0], None)
    b.reset(path[0], None)
    a.advance(path[0], u, 0.3, path[-1])
    for k in range(6):
        b.advance(path[k], u, 0.05, path[k + 1])
    np.testing.assert_allclose(a.state(), b.state(), rtol=1e-10, atol=1e-12)
    assert a.estimate(path[-1]) == pytest.approx(b.estimate(path[-1]), abs=1e-12)


@pytest.mark.parametrize('kind', ['dob1', 'dob2'])
def test_stall_on_a_curve_does_not_upset_the_estimate(kind):
    # Far from the origin (|p| ~ 5 m, where s(xi) and its heading derivative are large) and turning:
    # a 0.3 s gap between samples must leave the estimate close to what 0.05 s ticks give.
    d, u = 0.1, np.array([0.3, 0.3])
    obs_gap, obs_ticks = make_wmr_observer(kind, 0.05), make_wmr_observer(kind, 0.05)
    xi = np.array([3.0, 4.0, 1.0])
    obs_gap.reset(xi, None)
    obs_ticks.reset(xi, None)
    for _ in range(60):     # converge on the constant disturbance first
        nxt = uc.rk4_step(uc.follower_rate, xi, 0.05, u, d, RHO)
        obs_gap.advance(xi, u, 0.05, nxt)
        obs_ticks.advance(xi, u, 0.05, nxt)
        xi = nxt
    path = [xi]
    for _ in range(6):
        path.append(uc.rk4_step(uc.follower_rate, path[-1], 0.05, u, d, RHO))
    obs_gap.advance(path[0], u, 0.3, path[-1])
    for k in range(6):
        obs_ticks.advance(path[k], u, 0.05, path[k + 1])
    assert abs(obs_gap.estimate(path[-1]) - obs_ticks.estimate(path[-1])) < 0.01
    assert abs(obs_gap.estimate(path[-1]) - d) < 0.02


@pytest.mark.parametrize('kind', ['dob1', 'dob2'])
def test_observers_match_the_seed_reference_implementation(kind):
    """observers/wmr_dob.py against a second implementation written from the seed's Case 1 / Case 2 equations
    (test/seed_references.py: the matrix forms with l = dq/dxi by finite differences), on a random path with
    normal ticks, late samples (split advances) and a reset that continues from the previous estimate.
    Measured agreement ~1e-10 (the finite-difference gradient); a sign or gain slip differs by > 1e-2."""
    from seed_references import Dob1Reference, Dob2Reference
    delta = 0.05
    obs = make_wmr_observer(kind, delta)
    ref = (Dob1Reference(10.0, delta, RHO) if kind == 'dob1' else
           Dob2Reference([1.0, 2.0], obs.L, delta, RHO))
    gen = np.random.default_rng(5)
    xi = np.array([1.5, -2.0, 0.3])
    obs.reset(xi, None)
    ref.reset(xi, 0.0 if kind == 'dob1' else None)
    worst, spread = 0.0, []
    for k in range(300):
        dt = delta * (3 if k % 37 == 36 else 1)          # a late sample now and then
        u = gen.normal(size=2) * [0.4, 0.8]
        nxt = uc.rk4_step(uc.follower_rate, xi, dt, u, 0.2 * np.sin(0.05 * k), RHO)
        obs.advance(xi, u, dt, nxt)
        ref.advance(xi, u, dt, nxt)
        if k == 150:                                      # restart from the previous estimate state
            prev = obs.estimate_state(nxt)
            obs.reset(nxt, prev)
            ref.reset(nxt, prev)
        xi = nxt
        d_obs, d_ref = obs.estimate(xi), ref.estimate(xi)
        worst = max(worst, abs(d_obs - d_ref))
        spread.append(d_obs)
    assert np.ptp(spread) > 0.1
    assert worst <= 1e-8, worst


def test_no_dob_baseline_estimates_exactly_zero_and_keeps_no_state():
    """The 'no DOB' runs score the zero estimate against the true disturbance: anything else biases the
    baseline every comparison divides by."""
    obs = make_wmr_observer('none', 0.05)
    xi = np.array([1.0, -2.0, 0.5])
    obs.reset(xi)
    obs.advance(xi, [0.3, 0.2], 0.05, xi + 0.01)
    assert obs.estimate(xi) == 0.0 and obs.estimate_state(xi) is None
    assert obs.state().size == 0


def test_butterworth_and_filter_equal_scipy_signal():
    """models/disturbances.py's own 2nd-order Butterworth and IIR filter (the plants no longer import
    scipy.signal) give scipy.signal.butter / lfilter's numbers: the recorded noise sequences are unchanged."""
    import scipy.signal
    from dob_control_ros.models.disturbances import butter2_lowpass, lfilter2
    rng = np.random.default_rng(5)
    for wn in (0.004, 0.02, 0.1, 0.5, 0.9):
        b, a = butter2_lowpass(wn)
        b_ref, a_ref = scipy.signal.butter(2, wn)
        assert np.allclose(b, b_ref, rtol=1e-12, atol=1e-15) and np.allclose(a, a_ref, rtol=1e-12, atol=1e-15), wn
        x, zi = rng.standard_normal(3000), rng.standard_normal(2)
        y, zf = lfilter2(b, a, x, zi)
        y_ref, zf_ref = scipy.signal.lfilter(b_ref, a_ref, x, zi=zi)
        scale = np.max(np.abs(y_ref))     # round-off grows with the gain at low cut-offs: measured 3e-11 relative
        assert np.max(np.abs(y - y_ref)) < 1e-9 * scale and np.max(np.abs(zf - zf_ref)) < 1e-9 * scale, wn
