"""Edges of the seed-003 4-channel teleoperation side (controllers/teleop.py) that the closed-loop tests of
test_el_observers.py do not reach: refusals and their messages (the node prints them as the reason it will not
start), the defaults, the signal filter, the force/torque limits, the estimate bound and its counters, the long
interval split into Euler steps, reset(), the per-sample cache, cartesian_state and the returned dictionaries.
Written against surviving mutants (tools/mutation_score.py). Expected values come from the module docstring's
equations (61), (62), (69), (70), (67)/(68), the planar arm's closed-form kinematics and hand calculation."""
import math

import numpy as np
import pytest

from dob_control_ros.controllers.teleop import FirstOrderLowPass, FourChannelSide, derived_error_gains
from dob_control_ros.models.el import TwoLinkPlanarArm, cartesian_dynamics

# the slave arm of seed 003 (Fig. 13) with calibrated kinematics that differ from the dynamic lengths and from
# each other, so a swapped or wrong length shows
K1, K2 = 0.45, 0.55
Q, QD, QDD = np.array([0.3, 1.1]), np.array([0.5, -0.2]), np.array([-1.3, 0.7])
GAINS = dict(kv=[40.0, 55.0], kp=[30.0, 45.0], c_mf=[1.5, 0.7], c_sf=[0.8, 1.2], observer_gain=[50.0, 30.0])


def arm():
    return TwoLinkPlanarArm(1.5, 1.5, 0.5, 0.5, kinematic_lengths=(K1, K2))


def side(role='master', **kw):
    return FourChannelSide(arm(), role, **dict(GAINS, **kw))


def closed_form_kinematics(q, qd, qdd):
    """x = (k1 c1 + k2 c12, k1 s1 + k2 s12) and its first two time derivatives, by hand."""
    s1, c1, s12, c12 = math.sin(q[0]), math.cos(q[0]), math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    w1, w12, a1, a12 = qd[0], qd[0] + qd[1], qdd[0], qdd[0] + qdd[1]
    x = np.array([K1 * c1 + K2 * c12, K1 * s1 + K2 * s12])
    xd = np.array([-K1 * s1 * w1 - K2 * s12 * w12, K1 * c1 * w1 + K2 * c12 * w12])
    xdd = np.array([-K1 * (c1 * w1 ** 2 + s1 * a1) - K2 * (c12 * w12 ** 2 + s12 * a12),
                    K1 * (-s1 * w1 ** 2 + c1 * a1) + K2 * (-s12 * w12 ** 2 + c12 * a12)])
    return x, xd, xdd


def law(role, q, qd, ox, oxd, oxdd, fh, fe, f_hat, gains=GAINS, use_acc=True):
    """(61)/(62) written out: the Cartesian control force before any limit, and dx, dx'."""
    mx, nx, _ = cartesian_dynamics(arm(), q, qd)
    x, xd, _ = closed_form_kinematics(q, qd, np.zeros(2))
    kv, kp, cmf, csf = (np.array(gains[k]) for k in ('kv', 'kp', 'c_mf', 'c_sf'))
    acc = np.asarray(oxdd) if use_acc else np.zeros(2)
    if role == 'master':
        dx, dxd = x - ox, xd - oxd
        f = mx @ (acc - kv * dxd - kp * dx + cmf * (fh - fe)) + nx - fh - f_hat
    else:
        dx, dxd = ox - x, oxd - xd
        f = mx @ (acc + kv * dxd + kp * dx + csf * (fh - fe)) + nx + fe - f_hat
    return f, dx, dxd


# other side's channel and the measured forces of one sample
OX, OXD, OXDD = np.array([0.1, 0.75]), np.array([0.2, -0.1]), np.array([1.5, -0.8])
FH, FE = np.array([2.0, -1.0]), np.array([-0.5, 3.0])


# ------------------------------------------------------------------------------------------------ construction
def test_refuses_an_unknown_role_naming_the_choices():
    with pytest.raises(ValueError, match=r"^role must be one of \('master', 'slave'\), got 'operator'$"):
        FourChannelSide(arm(), 'operator', **GAINS)


@pytest.mark.parametrize('kw, name', [('kv', 'K_v'), ('kp', 'K_p'), ('c_mf', 'C_mf'), ('c_sf', 'C_sf'),
                                      ('observer_gain', 'NDOB gain L')])
def test_gains_are_refused_when_not_positive_finite_or_of_the_wrong_size(kw, name):
    """Each gain names itself in its refusal (the node prints it); 0, inf and 3 values are refused."""
    with pytest.raises(ValueError, match=rf'^{name} must be > 0 per joint, got 0\.0$'):
        side(**{kw: 0.0})
    with pytest.raises(ValueError, match=rf'^{name} must be > 0 per joint, got inf$'):
        side(**{kw: math.inf})
    with pytest.raises(ValueError, match=rf'^{name} has 3 values, the model has 2 joints$'):
        side(**{kw: [1.0, 2.0, 3.0]})


@pytest.mark.parametrize('kw, name', [('force_limit', 'force limit'), ('torque_limit', 'torque limit'),
                                      ('estimate_bound', 'estimate bound')])
def test_limits_accept_inf_and_refuse_zero_and_nan(kw, name):
    """A limit may be inf (none) but not 0, negative or NaN; the refusal names the limit."""
    np.testing.assert_array_equal(getattr(side(**{kw: math.inf}), kw), [math.inf, math.inf])
    np.testing.assert_array_equal(getattr(side(**{kw: [3.0, math.inf]}), kw), [3.0, math.inf])
    for bad, shown in ((0.0, r'0\.0'), (-1.0, r'-1\.0'), (math.nan, 'nan')):
        with pytest.raises(ValueError, match=rf'^{name} must be > 0 per joint \(inf = none\), got {shown}$'):
            side(**{kw: bad})
    with pytest.raises(ValueError, match=rf'^{name} has 1 values, the model has 2 joints$'):
        side(**{kw: [1.0]})


@pytest.mark.parametrize('gamma, shown', [(0.0, r'0\.0'), (-1.0, r'-1\.0'), (math.nan, 'nan'), (math.inf, 'inf')])
def test_gamma_must_be_positive_and_finite(gamma, shown):
    with pytest.raises(ValueError, match=rf'^gamma must be > 0, got {shown}$'):
        side(gamma=gamma)


@pytest.mark.parametrize('hz, shown', [(-1.0, r'-1\.0'), (math.nan, 'nan'), (math.inf, 'inf')])
def test_filter_cut_off_must_be_finite_and_not_negative(hz, shown):
    with pytest.raises(ValueError, match=rf'^filter cut-off must be >= 0 Hz \(0 = off\), got {shown}$'):
        FirstOrderLowPass(2, hz)
    with pytest.raises(ValueError, match=r'^filter cut-off must be >= 0 Hz \(0 = off\), got '):
        side(signal_filter_hz=hz)


def test_defaults_and_initial_state():
    """Defaults of the signature: gamma 1, NDOB on, 2 Hz filters, acceleration channel on, no limits; zero estimate,
    no saturation yet; the three filters (other side's acceleration, f_h, f_e) of the side's size."""
    s = FourChannelSide(arm(), 'slave', *(GAINS[k] for k in ('kv', 'kp', 'c_mf', 'c_sf', 'observer_gain')))
    assert s.role == 'slave' and s.n == 2 and s.gamma == 1.0
    assert s.use_observer is True and s.use_acc is True
    for lim in (s.force_limit, s.torque_limit, s.estimate_bound):
        np.testing.assert_array_equal(lim, [math.inf, math.inf])
    assert s.f_hat.dtype == float
    np.testing.assert_array_equal(s.f_hat, [0.0, 0.0])
    assert s.saturated is False and s.saturation_count == 0 and s.last == {}
    assert sorted(s.filters) == ['acc_other', 'f_e', 'f_h']
    for f in s.filters.values():
        assert isinstance(f, FirstOrderLowPass) and f.n == 2 and f.y is None
        assert f.wc == pytest.approx(2.0 * math.pi * 2.0, rel=1e-15)
    np.testing.assert_array_equal(s.kv, GAINS['kv'])
    np.testing.assert_array_equal(s.kp, GAINS['kp'])
    np.testing.assert_array_equal(s.c_mf, GAINS['c_mf'])
    np.testing.assert_array_equal(s.c_sf, GAINS['c_sf'])
    np.testing.assert_array_equal(s.L, GAINS['observer_gain'])
    # the flags are stored as booleans of what was given
    t = side(use_observer=0, use_acceleration_channel=0, gamma=0.5, signal_filter_hz=0.0)
    assert t.use_observer is False and t.use_acc is False and t.gamma == 0.5
    assert all(f.wc == 0.0 for f in t.filters.values())


# ------------------------------------------------------------------------------------------------ the filter
def test_low_pass_starts_at_the_first_sample_and_follows_the_exact_discretisation():
    """y' = w_c (u - y) with u held over dt: y1 = y0 + (1 - exp(-2 pi f_c dt)) (u1 - y0); the first sample (and
    the first after y is cleared) is taken as it is; dt <= 0 holds the output."""
    f = FirstOrderLowPass(2, 3.0)
    assert f.n == 2 and f.y is None and f.wc == pytest.approx(6.0 * math.pi, rel=1e-15)
    u0 = np.array([1.0, -2.0])
    y0 = f(u0, 0.01)
    np.testing.assert_array_equal(y0, u0)
    u0[:] = 100.0                                      # the filter holds its own copy of the first sample
    np.testing.assert_array_equal(f.y, [1.0, -2.0])
    a = 1.0 - math.exp(-6.0 * math.pi * 0.01)          # 0.1718...
    y1 = f([3.0, 2.0], 0.01)
    np.testing.assert_allclose(y1, [1.0 + a * 2.0, -2.0 + a * 4.0], rtol=1e-14)
    y2 = f([3.0, 2.0], 0.02)                           # a longer interval: 1 - exp(-w_c 2 dt)
    a2 = 1.0 - math.exp(-6.0 * math.pi * 0.02)
    np.testing.assert_allclose(y2, y1 + a2 * (np.array([3.0, 2.0]) - y1), rtol=1e-14)
    for dt in (0.0, -0.5):                             # no time passed (or a clock going back): no change
        np.testing.assert_array_equal(f([50.0, 50.0], dt), y2)
    f.y = None
    np.testing.assert_array_equal(f([7.0, 8.0], 0.01), [7.0, 8.0])


def test_low_pass_of_zero_cut_off_passes_every_sample_through_as_floats():
    """cut-off 0 = off: the output is each input itself, converted to float (integers in, floats out)."""
    f = FirstOrderLowPass(2, 0.0)
    for u in ([1, 2], [5, -3], [0, 4]):
        y = f(u, 0.01)
        assert y.dtype == float
        np.testing.assert_array_equal(y, u)
    g = FirstOrderLowPass(2, 0.5)                      # small cut-offs are accepted; first sample as float
    y = g([1, 2], 0.01)
    assert y.dtype == float and y.tolist() == [1.0, 2.0]
    np.testing.assert_allclose(g([2, 2], 1.0), [1.0 + (1.0 - math.exp(-math.pi)), 2.0], rtol=1e-14)


# ------------------------------------------------------------------------------------------------ kinematics
def test_cartesian_state_is_the_closed_form_planar_kinematics():
    """(x, x', x'') = (h(q), J q', J' q' + J q'') of the calibrated kinematics, for both roles."""
    for role in ('master', 'slave'):
        got = side(role).cartesian_state(Q, QD, QDD)
        for g, e in zip(got, closed_form_kinematics(Q, QD, QDD)):
            np.testing.assert_allclose(g, e, rtol=0, atol=1e-14)
    # at rest only gravity-free kinematics remain: x'' = J q''
    x, xd, xdd = side().cartesian_state(Q, np.zeros(2), QDD)
    np.testing.assert_allclose(xdd, closed_form_kinematics(Q, np.zeros(2), QDD)[2], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(xd, [0.0, 0.0])


# ------------------------------------------------------------------------------------------------ control
@pytest.mark.parametrize('role', ['master', 'slave'])
def test_control_returns_the_law_its_joint_torque_and_the_sample_it_used(role):
    """(61)/(62) minus the estimate, tau = J^T f (49), and the dictionaries: f is the applied force, f_hat a copy
    of the estimate, x, x', dx of this sample; `last` keeps M_x, N_x, dx, dx', x, x' for observe()."""
    s = side(role, signal_filter_hz=0.0)
    f_hat = np.array([0.4, -0.3])
    s.reset(f_hat)
    out = s.control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    f, dx, dxd = law(role, Q, QD, OX, OXD, OXDD, FH, FE, f_hat)
    jac = arm().jacobian(Q)
    x, xd, _ = closed_form_kinematics(Q, QD, np.zeros(2))
    assert sorted(out) == ['dx', 'f', 'f_hat', 'tau', 'x', 'xd']
    np.testing.assert_allclose(out['f'], f, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out['tau'], jac.T @ f, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out['f_hat'], f_hat)
    out['f_hat'][:] = 9.0                              # a copy: the caller cannot change the estimate
    np.testing.assert_array_equal(s.f_hat, f_hat)
    np.testing.assert_allclose(out['x'], x, atol=1e-15)
    np.testing.assert_allclose(out['xd'], xd, atol=1e-15)
    np.testing.assert_allclose(out['dx'], dx, atol=1e-15)
    mx, nx, _ = cartesian_dynamics(arm(), Q, QD)
    assert sorted(s.last) == ['dx', 'dxd', 'mx', 'nx', 'x', 'xd']
    np.testing.assert_allclose(s.last['mx'], mx, rtol=1e-14)
    np.testing.assert_allclose(s.last['nx'], nx, rtol=1e-14)
    np.testing.assert_allclose(s.last['dx'], dx, atol=1e-15)
    np.testing.assert_allclose(s.last['dxd'], dxd, atol=1e-15)
    np.testing.assert_allclose(s.last['x'], x, atol=1e-15)
    np.testing.assert_allclose(s.last['xd'], xd, atol=1e-15)


@pytest.mark.parametrize('role', ['master', 'slave'])
def test_control_without_observer_or_acceleration_channel(role):
    """use_observer=False: the estimate is not subtracted (still reported); no acceleration channel: the other
    side's x'' does not enter."""
    f_hat = np.array([0.4, -0.3])
    s = side(role, signal_filter_hz=0.0, use_observer=False)
    s.reset(f_hat)
    out = s.control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    np.testing.assert_allclose(out['f'], law(role, Q, QD, OX, OXD, OXDD, FH, FE, 0.0)[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out['f_hat'], f_hat)
    s = side(role, signal_filter_hz=0.0, use_acceleration_channel=False)
    out = s.control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    np.testing.assert_allclose(out['f'], law(role, Q, QD, OX, OXD, OXDD, FH, FE, 0.0, use_acc=False)[0],
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('role', ['master', 'slave'])
def test_control_filters_the_other_sides_acceleration_and_both_forces_and_reset_restarts_them(role):
    """With a 5 Hz cut-off the law sees u0 + (1 - exp(-2 pi 5 dt)) (u1 - u0) for each of x_other'', f_h, f_e at the
    second sample; the first sample, and the first after reset(), pass unfiltered."""
    dt = 0.01
    s = side(role, signal_filter_hz=5.0)
    s.control(Q, QD, OX, OXD, OXDD, FH, FE, dt)
    a = 1.0 - math.exp(-2.0 * math.pi * 5.0 * dt)
    oxdd1, fh1, fe1 = np.array([-0.4, 2.2]), np.array([0.5, 0.5]), np.array([1.0, -2.0])
    out = s.control(Q, QD, OX, OXD, oxdd1, fh1, fe1, dt)
    filt = [u0 + a * (u1 - u0) for u0, u1 in ((OXDD, oxdd1), (FH, fh1), (FE, fe1))]
    np.testing.assert_allclose(out['f'], law(role, Q, QD, OX, OXD, *filt, 0.0)[0], rtol=1e-12, atol=1e-12)
    s.reset()
    assert all(f.y is None for f in s.filters.values())
    out = s.control(Q, QD, OX, OXD, oxdd1, fh1, fe1, dt)
    np.testing.assert_allclose(out['f'], law(role, Q, QD, OX, OXD, oxdd1, fh1, fe1, 0.0)[0], rtol=1e-12, atol=1e-12)


def test_force_limit_clips_each_axis_and_torque_limit_each_joint():
    """force_limit clips the Cartesian f per axis before tau = J^T f; torque_limit clips tau per joint, and the
    returned f is then the force the clipped torque exerts, J^-T tau."""
    f_free = law('master', Q, QD, OX, OXD, OXDD, FH, FE, 0.0)[0]
    jac = arm().jacobian(Q)
    lim = np.array([0.25, 0.5]) * np.abs(f_free)       # both axes clipped, with different limits
    out = side(signal_filter_hz=0.0, force_limit=lim).control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    np.testing.assert_allclose(out['f'], np.sign(f_free) * lim, rtol=1e-12)
    np.testing.assert_allclose(out['tau'], jac.T @ (np.sign(f_free) * lim), rtol=1e-12)
    big = side(signal_filter_hz=0.0, force_limit=2.0 * np.abs(f_free)).control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    np.testing.assert_allclose(big['f'], f_free, rtol=1e-12)               # below the limit: untouched
    tau_free = jac.T @ f_free
    tl = np.array([0.3, 0.6]) * np.abs(tau_free)
    out = side(signal_filter_hz=0.0, torque_limit=tl).control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    np.testing.assert_allclose(out['tau'], np.sign(tau_free) * tl, rtol=1e-12)
    np.testing.assert_allclose(out['f'], np.linalg.solve(jac.T, np.sign(tau_free) * tl), rtol=1e-12)
    tl = np.array([2.0 * abs(tau_free[0]), 0.5 * abs(tau_free[1])])         # only joint 2 clipped
    out = side(signal_filter_hz=0.0, torque_limit=tl).control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    np.testing.assert_allclose(out['tau'], [tau_free[0], 0.5 * tau_free[1]], rtol=1e-12)


def test_the_dynamics_of_each_new_sample_are_used():
    """The per-sample cache of M_x, N_x must miss when either q or q' changes (N_x depends on both)."""
    s = side(signal_filter_hz=0.0)
    s.control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    for q, qd in ((Q, np.array([-1.0, 2.0])), (np.array([0.6, 1.4]), np.array([-1.0, 2.0])), (Q, QD)):
        out = s.control(q, qd, OX, OXD, OXDD, FH, FE, 1e-3)
        np.testing.assert_allclose(out['f'], law('master', q, qd, OX, OXD, OXDD, FH, FE, 0.0)[0], rtol=1e-12,
                                   atol=1e-12)
        np.testing.assert_allclose(s.last['nx'], cartesian_dynamics(arm(), q, qd)[1], rtol=1e-14)
    # observe() after control() at another q' must not reuse control's N_x either (checked via the meas term)
    s.reset()
    s.control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    qd1 = np.array([-1.0, 2.0])
    got = s.observe(Q, qd1, QDD, np.zeros(2), FH, FE, np.zeros(2), np.zeros(2), 1e-3)
    mx, nx, jac = cartesian_dynamics(arm(), Q, qd1)
    meas = mx @ closed_form_kinematics(Q, qd1, QDD)[2] + nx - FH
    np.testing.assert_allclose(got, 1e-3 * np.array(GAINS['observer_gain']) * meas, rtol=1e-12)


# ------------------------------------------------------------------------------------------------ the NDOB
def plant_qdd(role, q, qd, f_ctrl, f_d):
    """q'' of the side's own (perfectly modelled) plant: M_x x'' + N_x = f + f_h + f_d (master), f - f_e + f_d."""
    ext = FH if role == 'master' else -FE
    return arm().forward_dynamics(q, qd, arm().jacobian(q).T @ (f_ctrl + ext + f_d))


def psi_t_s(role, q, qd, s):
    """+-Psi_x^T s of (69)/(70), Psi_x = (C_mf^-1 + C_sf^-1)^-1 C_own^-1 M_x^-1 (67)/(68)."""
    cmf, csf = np.array(GAINS['c_mf']), np.array(GAINS['c_sf'])
    own = cmf if role == 'master' else csf
    psi = np.diag(1.0 / (1.0 / cmf + 1.0 / csf) / own) @ np.linalg.inv(cartesian_dynamics(arm(), q, qd)[0])
    return (1.0 if role == 'master' else -1.0) * psi.T @ s


F_CTRL, F_D, DX, DXD = np.array([3.0, -4.0]), np.array([1.2, 0.8]), np.array([0.02, -0.01]), np.array([0.1, 0.3])


@pytest.mark.parametrize('role', ['master', 'slave'])
def test_a_long_interval_is_split_into_euler_steps_of_l_h_at_most_0_2(role):
    """With L = (50, 30) and dt = 19 ms (L_max dt = 0.95) the NDOB takes n = 5 Euler steps of h = dt/5 with the
    inputs held: f_hat_n = (1 - L h)^n f_hat_0 + (1 - (1 - L h)^n) drive / L, drive = L f_d +- Psi^T s. A single
    step of 19 ms, or 4 or 6 steps, differ by > 1 %."""
    L = np.array(GAINS['observer_gain'])
    s = side(role, gamma=2.0)
    f0 = np.array([0.5, -0.7])
    for dt, n in ((0.019, 5), (0.02, 5), (0.004, 1), (0.0041, 2)):      # L_max dt = 0.95, 1.0 (boundary), 0.2, 0.205
        s.reset(f0)
        qdd = plant_qdd(role, Q, QD, F_CTRL, F_D)
        got = s.observe(Q, QD, qdd, F_CTRL, FH, FE, DX, DXD, dt)
        drive = L * F_D + psi_t_s(role, Q, QD, DXD + 2.0 * DX)
        g = (1.0 - L * dt / n) ** n
        np.testing.assert_allclose(got, g * f0 + (1.0 - g) * drive / L, rtol=1e-10, err_msg=f'dt {dt}')
        assert got is s.f_hat and not s.saturated


@pytest.mark.parametrize('role', ['master', 'slave'])
def test_observe_with_gamma_below_one(role):
    """s = dx' + gamma dx with a gamma < 1 (accepted): one Euler step from zero gives dt (L f_d +- Psi^T s)."""
    s = side(role, gamma=0.25)
    got = s.observe(Q, QD, plant_qdd(role, Q, QD, F_CTRL, F_D), F_CTRL, FH, FE, DX, DXD, 1e-3)
    expect = 1e-3 * (np.array(GAINS['observer_gain']) * F_D + psi_t_s(role, Q, QD, DXD + 0.25 * DX))
    np.testing.assert_allclose(got, expect, rtol=1e-10)


def test_observe_without_time_or_without_observer_leaves_the_estimate_and_counters():
    """dt = 0, dt < 0, dt = NaN, or use_observer=False: f_hat is returned as it is (even outside the bound: it is
    not clipped), saturated and saturation_count do not change."""
    qdd = plant_qdd('master', Q, QD, F_CTRL, F_D)
    for kw, dt in ((dict(), 0.0), (dict(), -1e-3), (dict(), math.nan), (dict(use_observer=False), 1e-3)):
        s = side(estimate_bound=0.1, **kw)
        s.reset([5.0, -5.0])
        got = s.observe(Q, QD, qdd, F_CTRL, FH, FE, DX, DXD, dt)
        np.testing.assert_array_equal(got, [5.0, -5.0])
        np.testing.assert_array_equal(s.f_hat, [5.0, -5.0])
        assert s.saturated is False and s.saturation_count == 0


def test_estimate_bound_clips_per_axis_and_counts_saturated_steps():
    """f_hat is clipped to +-estimate_bound per axis; saturated says whether this step clipped, saturation_count
    counts the clipped steps (reset() does not clear it)."""
    L, dt = np.array(GAINS['observer_gain']), 1e-3
    f_d = np.array([400.0, -300.0])                   # one step from 0: dt L f_d = (20, -9) before the bound
    qdd = plant_qdd('master', Q, QD, F_CTRL, f_d)
    s = side(estimate_bound=[2.0, 50.0])
    raw = dt * (L * f_d + psi_t_s('master', Q, QD, DXD + DX))
    got = s.observe(Q, QD, qdd, F_CTRL, FH, FE, DX, DXD, dt)
    np.testing.assert_allclose(got, [2.0, raw[1]], rtol=1e-10)
    assert s.saturated is True and s.saturation_count == 1
    s.reset()
    qdd0 = plant_qdd('master', Q, QD, F_CTRL, np.zeros(2))
    got = s.observe(Q, QD, qdd0, F_CTRL, FH, FE, np.zeros(2), np.zeros(2), dt)    # nothing to estimate
    np.testing.assert_allclose(got, [0.0, 0.0], atol=1e-9)
    assert s.saturated is False and s.saturation_count == 1
    s.reset([-3.0, 0.0])
    got = s.observe(Q, QD, qdd0, F_CTRL, FH, FE, np.zeros(2), np.zeros(2), dt)    # relaxing but still beyond -2
    np.testing.assert_allclose(got, [-2.0, 0.0], atol=1e-9)
    assert s.saturated is True and s.saturation_count == 2


def test_reset_zeroes_or_sets_a_float_copy_of_the_estimate():
    """reset() puts f_hat back to zeros of the side's size; reset(v) stores v as floats, not the caller's array."""
    s = side()
    s.observe(Q, QD, plant_qdd('master', Q, QD, F_CTRL, F_D), F_CTRL, FH, FE, DX, DXD, 1e-3)
    assert np.abs(s.f_hat).max() > 1e-3
    s.reset()
    assert s.f_hat.shape == (2,) and s.f_hat.dtype == float
    np.testing.assert_array_equal(s.f_hat, [0.0, 0.0])
    v = np.array([1.5, -2.5])
    s.reset(v)
    v[:] = 0.0
    np.testing.assert_array_equal(s.f_hat, [1.5, -2.5])
    s.reset([1, -2])                                   # integers in, float estimate out (and reported as floats)
    assert s.f_hat.dtype == float
    out = s.control(Q, QD, OX, OXD, OXDD, FH, FE, 1e-3)
    assert out['f_hat'].dtype == float and out['f_hat'].tolist() == [1.0, -2.0]


# ------------------------------------------------------------------------------------------------ (65)-(66)
def test_derived_error_gains_with_unequal_force_scalings():
    """K = (C_mf^-1 + C_sf^-1)^-1 (C_mf^-1 K_m + C_sf^-1 K_s): with C_mf = 2, C_sf = 3 the weight is 6/5, so
    K_v = 1.2 (40/2 + 90/3) = 60 and K_p = 1.2 (20/2 + 60/3) = 36; per axis with arrays."""
    kv, kp = derived_error_gains(40.0, 20.0, 90.0, 60.0, 2.0, 3.0)
    assert kv == pytest.approx(60.0, rel=1e-14) and kp == pytest.approx(36.0, rel=1e-14)
    kv, kp = derived_error_gains([40.0, 10.0], [20.0, 8.0], [90.0, 10.0], [60.0, 2.0], [2.0, 4.0], [3.0, 4.0])
    np.testing.assert_allclose(kv, [60.0, 10.0], rtol=1e-14)      # equal C: the mean of the two sides
    np.testing.assert_allclose(kp, [36.0, 5.0], rtol=1e-14)
    kv, kp = derived_error_gains(40.0, 20.0, 90.0, 60.0, 4.0, 0.5)    # C_mf > 1 > C_sf: weight 4/9
    assert kv == pytest.approx(4.0 / 9.0 * (10.0 + 180.0), rel=1e-14)
    assert kp == pytest.approx(4.0 / 9.0 * (5.0 + 120.0), rel=1e-14)
