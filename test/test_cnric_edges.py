"""Edges of the C-NRIC (controllers/cnric.py) that the closed-loop tests of test_cnric.py do not reach: refusals and
their messages (the node prints them as the reason it will not start), the accepted boundaries, reset and
advance_nominal, the QP as built (box values, H blocks, the lambda cost changed after construction), the fallback
paths (solver status, non-finite solution), the lambda box for bounds replaced after construction, and the solver
settings. Written against surviving mutants (tools/mutation_score.py).

Most tests drive a 2-joint model with a constant diagonal mass matrix and constant C qd + g, so that every quantity
of the law is a hand calculation from the module doc: phi_n = -(k_v e_nd' + k_p e_nd), qdd_free = qdd_d + phi_n,
tau_a = K (e_nr' + L_p e_nr), p = e_nr + dt e_nr', tau_c = M (qdd_d + (1 - lambda) phi_n) + C qd + g."""
import itertools
import math
import warnings

import numpy as np
import pytest
from proxsuite import proxqp

from dob_control_ros.controllers.cnric import ConstrainedNric


class DiagModel:
    """EulerLagrangeModel with M = diag(m) and C qd + g = nle, both constant."""

    def __init__(self, m, nle):
        self.m = np.diag(np.asarray(m, dtype=float))
        self.nle = np.asarray(nle, dtype=float)
        self.dof = len(m)

    def mass_matrix(self, q):
        return self.m.copy()

    def nonlinear_effects(self, q, qd):
        return self.nle.copy()


M_DIAG, NLE = np.array([2.0, 0.5]), np.array([1.0, -0.5])
MODEL = DiagModel(M_DIAG, NLE)
DT = 0.01
K, LP, KV, KP = np.array([10.0, 20.0]), np.array([3.0, 4.0]), np.array([2.0, 1.0]), np.array([5.0, 6.0])
Q0, QD0 = np.array([0.1, -0.2]), np.array([0.3, 0.0])
Q_R, QD_R = np.array([0.05, -0.1]), np.array([0.1, 0.2])
Q_D, QD_D, QDD_D = np.array([0.0, 0.0]), np.array([0.0, 0.1]), np.array([1.0, -1.0])
MEAS = (Q_R, QD_R, Q_D, QD_D, QDD_D)
GAINS = dict(dt=DT, k_tau_a=K, lp=LP, kv=KV, kp=KP, tau_a_bound=5.0, phi_bound=0.5)   # the defaults are 6-joint


def make(mode='nric', **kw):
    return ConstrainedNric(MODEL, mode=mode, **dict(dict(GAINS, q0=Q0, qd0=QD0), **kw))


def hand(q_n=Q0, qd_n=QD0, dt=DT):
    """The law's terms by hand, for MEAS and the nominal state (q_n, qd_n)."""
    phi = -(KV * (qd_n - QD_D) + KP * (q_n - Q_D))
    qdd_free = QDD_D + phi
    e, ed = q_n - Q_R, qd_n - QD_R
    return dict(phi=phi, qdd_free=qdd_free, e=e, ed=ed, tau_a=K * (ed + LP * e), p=e + dt * ed,
                tau_c=M_DIAG * qdd_free + NLE)


def box_qp(H, g, l, u):
    """min 1/2 x'Hx + g'x s.t. l <= x <= u by enumerating active sets (H > 0, small): the x whose KKT conditions
    hold, with z = -(Hx + g) (ProxSuite's sign: z > 0 on an active upper bound)."""
    nx = len(g)
    for act in itertools.product((0, -1, 1), repeat=nx):
        free = [i for i in range(nx) if act[i] == 0]
        fixed = [i for i in range(nx) if act[i] != 0]
        x = np.array([l[i] if act[i] < 0 else u[i] if act[i] > 0 else 0.0 for i in range(nx)])
        if free:
            x[free] = np.linalg.solve(H[np.ix_(free, free)], -(g[free] + H[np.ix_(free, fixed)] @ x[fixed]))
        z = -(H @ x + g)
        if all(l[i] - 1e-12 <= x[i] <= u[i] + 1e-12 for i in free) and all(
                z[i] >= -1e-12 if act[i] > 0 else z[i] <= 1e-12 for i in fixed):
            return x, z
    raise AssertionError('no KKT point')


# --------------------------------------------------------------------------------------------------------------
# Construction: refusals and their messages, accepted boundaries

REFUSALS = [
    (dict(mode='bogus'), r"^C-NRIC: mode must be one of \('nric', 'enr_bounds', 'torque_limit'\), got 'bogus'$"),
    (dict(dt=0.0), r'^C-NRIC: dt must be finite and > 0, got 0\.0$'),
    (dict(dt=-0.01), r'^C-NRIC: dt must be finite and > 0, got -0\.01$'),
    (dict(dt=math.inf), r'^C-NRIC: dt must be finite and > 0, got inf$'),
    (dict(dt=math.nan), r'^C-NRIC: dt must be finite and > 0, got nan$'),
    (dict(dt='0.01'), r'^C-NRIC: dt must be finite and > 0, got 0\.01$'),
    (dict(L=1.0), r'^C-NRIC: give both L and gamma, or k_tau_a = L \+ 1/gamma\^2$'),
    (dict(gamma=0.5), r'^C-NRIC: give both L and gamma, or k_tau_a = L \+ 1/gamma\^2$'),
    (dict(L=1.0, gamma=0.0), r'^C-NRIC: gamma must be > 0, got 0\.0$'),
    (dict(L=1.0, gamma=-2.0), r'^C-NRIC: gamma must be > 0, got -2\.0$'),
    (dict(L=1.0, gamma=math.inf), r'^C-NRIC: gamma must be > 0, got inf$'),
    (dict(L=1.0, gamma=math.nan), r'^C-NRIC: gamma must be > 0, got nan$'),
    (dict(L=-1.0, gamma=0.5), r'^C-NRIC: L must be >= 0 per joint, got -1\.0$'),
    (dict(L=[1.0, 2.0, 3.0], gamma=0.5), r'^C-NRIC: L has 3 values, the model has 2 joints$'),
    (dict(k_tau_a=0.0), r'^C-NRIC: \(L \+ I/gamma\^2\) must be > 0 per joint, got 0\.0$'),
    (dict(k_tau_a=[1.0, 2.0, 3.0]), r'^C-NRIC: \(L \+ I/gamma\^2\) has 3 values, the model has 2 joints$'),
    (dict(lp=0.0), r'^C-NRIC: L_p must be > 0 per joint, got 0\.0$'),
    (dict(lp=[1.0]), r'^C-NRIC: L_p has 1 values, the model has 2 joints$'),
    (dict(kv=-1.0), r'^C-NRIC: k_v must be > 0 per joint, got -1\.0$'),
    (dict(kv=[1.0, 2.0, 3.0]), r'^C-NRIC: k_v has 3 values, the model has 2 joints$'),
    (dict(kp=0.0), r'^C-NRIC: k_p must be > 0 per joint, got 0\.0$'),
    (dict(kp=[1.0, 2.0, 3.0]), r'^C-NRIC: k_p has 3 values, the model has 2 joints$'),
    (dict(c=0.0), r'^C-NRIC: lambda cost c must be finite and > 0, got 0\.0$'),
    (dict(c=-1.0), r'^C-NRIC: lambda cost c must be finite and > 0, got -1\.0$'),
    (dict(c=math.inf), r'^C-NRIC: lambda cost c must be finite and > 0, got inf$'),
    (dict(c=math.nan), r'^C-NRIC: lambda cost c must be finite and > 0, got nan$'),
    (dict(enr_lower=-0.1, enr_bound=[0.1, 0.1, 0.1]), r'^C-NRIC: e_nr upper bound has 3 values, the model has 2 joints$'),
    (dict(enr_lower=[-0.1]), r'^C-NRIC: e_nr lower bound has 1 values, the model has 2 joints$'),
    (dict(enr_bound=[0.1, 0.1, 0.1]), r'^C-NRIC: e_nr lower bound has 3 values, the model has 2 joints$'),
    (dict(tau_a_lower=-1.0, tau_a_bound=[1.0, 1.0, 1.0]), r'^C-NRIC: tau_a upper bound has 3 values, the model has 2 joints$'),
    (dict(tau_a_lower=[-1.0, -1.0, -1.0]), r'^C-NRIC: tau_a lower bound has 3 values, the model has 2 joints$'),
    (dict(phi_lower=[-0.1, -0.1], phi_bound=[0.1]), r'^C-NRIC: phi_n upper bound has 1 values, the model has 2 joints$'),
    (dict(phi_lower=[-0.1] * 3), r'^C-NRIC: phi_n lower bound has 3 values, the model has 2 joints$'),
    # lower = -upper when not given: an infinite upper bound is reported on the lower one first
    (dict(enr_bound=math.inf), r'^C-NRIC: e_nr lower bound must be finite \(use a large value for "none"\): '
                               r'\[-inf -inf\]$'),
    (dict(enr_lower=-0.1, enr_bound=math.inf), r'^C-NRIC: e_nr upper bound must be finite \(use a large value for '
                                               r'"none"\): \[inf inf\]$'),
    (dict(tau_a_bound=[1.0, math.nan]), r'^C-NRIC: tau_a lower bound must be finite \(use a large value for '
                                        r'"none"\): \[-1. nan\]$'),
    (dict(phi_lower=-0.1, phi_bound=[0.2, math.inf]), r'^C-NRIC: phi_n upper bound must be finite '),
    (dict(enr_lower=0.002, enr_bound=0.001), r'^C-NRIC: e_nr bounds have lower > upper: lower \[0\.002 0\.002\], '
                                             r'upper \[0\.001 0\.001\]$'),
    (dict(tau_a_lower=[-1.0, 2.0], tau_a_bound=[1.0, 1.0]), r'^C-NRIC: tau_a bounds have lower > upper: '),
    (dict(phi_lower=[0.0, -0.1], phi_bound=[0.2, -0.2]), r'^C-NRIC: phi_n bounds have lower > upper: '),
    (dict(enr_lower=0.001, enr_bound=0.005), r'^C-NRIC: e_nr bounds must contain 0 \(lower <= 0 <= upper\): '
                                             r'\[0\.001 0\.001\], \[0\.005 0\.005\]$'),
    (dict(tau_a_lower=[-1.0, 0.5], tau_a_bound=1.0), r'^C-NRIC: tau_a bounds must contain 0 \(lower <= 0 <= upper\)'),
    (dict(phi_lower=-0.5, phi_bound=[0.2, -0.1]), r'^C-NRIC: phi_n bounds must contain 0 \(lower <= 0 <= upper\)'),
    (dict(torque_limit=-1.0), r'^C-NRIC: torque_limit must be > 0 per joint \(inf = none\), got -1\.0$'),
    (dict(torque_limit=0.0), r'^C-NRIC: torque_limit must be > 0 per joint \(inf = none\), got 0\.0$'),
    (dict(torque_limit=math.nan), r'^C-NRIC: torque_limit must be > 0 per joint \(inf = none\), got nan$'),
    (dict(torque_limit=[5.0, math.nan]), r'^C-NRIC: torque_limit must be > 0 per joint \(inf = none\), got '),
    (dict(torque_limit=-math.inf), r'^C-NRIC: torque_limit must be > 0 per joint \(inf = none\), got -inf$'),
    (dict(torque_limit=[1.0, 1.0, 1.0]), r'^C-NRIC: torque_limit must be > 0 per joint \(inf = none\), got '),
    (dict(q0=[0.0, 0.0, 0.0]), r'^C-NRIC: q0/qd0 must have 2 values$'),
    (dict(qd0=[0.0]), r'^C-NRIC: q0/qd0 must have 2 values$'),
]


@pytest.mark.parametrize('kw, message', REFUSALS)
def test_refusals_name_the_parameter(kw, message):
    """Every bad parameter is refused with a message naming it (the node prints it and exits 2)."""
    for mode in ('nric', 'torque_limit'):
        with pytest.raises(ValueError, match=message):
            ConstrainedNric(MODEL, **dict(dict(GAINS, mode=mode), **kw))


@pytest.mark.parametrize('dof', [0, -1])
def test_a_model_without_joints_is_refused(dof):
    """A model reporting no (or a negative number of) joints is refused before anything else."""
    model = DiagModel([], [])
    model.dof = dof
    with pytest.raises(ValueError, match=rf'^C-NRIC: model has {dof} joints$'):
        ConstrainedNric(model)


def test_one_joint_model_runs_the_law():
    """n = 1 is a valid model: one NRIC step by hand."""
    ctl = ConstrainedNric(DiagModel([2.0], [0.5]), dt=0.01, k_tau_a=10.0, lp=3.0, kv=2.0, kp=5.0, q0=[0.1],
                          tau_a_bound=5.0, phi_bound=0.5)
    out = ctl.step([0.0], [0.0], [0.0], [0.0], [1.0])
    phi = -(2.0 * 0.0 + 5.0 * 0.1)                                   # -0.5
    assert out.phi_n.tolist() == pytest.approx([phi])
    assert out.tau.tolist() == pytest.approx([2.0 * (1.0 + phi) + 0.5 + 10.0 * (0.0 + 3.0 * 0.1)])


def test_accepted_boundaries():
    """Zero-width bounds (0 at both ends), a lower bound of exactly 0, infinite torque limits, an integer dt and a
    zero L (with gamma) are all valid."""
    ctl = make(enr_bound=0.0, tau_a_bound=0.0, phi_bound=0.0)
    for lo, up in ((ctl.enr_lower, ctl.enr_upper), (ctl.tau_a_lower, ctl.tau_a_upper), (ctl.phi_lower, ctl.phi_upper)):
        assert lo.tolist() == [0.0, 0.0] and up.tolist() == [0.0, 0.0]
    ctl = make(enr_lower=0.0, enr_bound=[0.1, 0.2], tau_a_lower=[-1.0, 0.0], tau_a_bound=[0.0, 2.0],
               phi_lower=[0.0, -0.3], phi_bound=[0.4, 0.0])
    assert ctl.enr_lower.tolist() == [0.0, 0.0] and ctl.enr_upper.tolist() == [0.1, 0.2]
    assert ctl.tau_a_lower.tolist() == [-1.0, 0.0] and ctl.tau_a_upper.tolist() == [0.0, 2.0]
    assert ctl.phi_lower.tolist() == [0.0, -0.3] and ctl.phi_upper.tolist() == [0.4, 0.0]
    ctl = make(torque_limit=math.inf)
    assert ctl.torque_limit.tolist() == [math.inf, math.inf]
    ctl = make(torque_limit=[math.inf, 3.0])
    assert ctl.torque_limit.tolist() == [math.inf, 3.0]
    ctl = make(dt=1)
    assert ctl.dt == 1.0 and type(ctl.dt) is float
    ctl = make(dt=0.5)
    assert ctl.dt == 0.5


def test_asymmetric_bounds_are_kept_as_given():
    """An explicit lower bound (scalar or per joint) is used, not -upper."""
    ctl = make(enr_lower=-0.002, enr_bound=0.005, tau_a_lower=[-3.0, -1.0], tau_a_bound=(2.0, 4.0),
               phi_lower=np.array([-0.1, -0.2]), phi_bound=0.3)
    assert ctl.enr_lower.tolist() == [-0.002, -0.002] and ctl.enr_upper.tolist() == [0.005, 0.005]
    assert ctl.tau_a_lower.tolist() == [-3.0, -1.0] and ctl.tau_a_upper.tolist() == [2.0, 4.0]
    assert ctl.phi_lower.tolist() == [-0.1, -0.2] and ctl.phi_upper.tolist() == [0.3, 0.3]
    ctl = make(enr_bound=[0.01, 0.02])
    assert ctl.enr_lower.tolist() == [-0.01, -0.02]


def test_k_tau_a_from_l_and_gamma():
    """(L + I/gamma^2): L = 0 is allowed, and the 1/gamma^2 term (gamma = 0.25: 16, not 1/gamma * 2 = 8)."""
    assert make(L=[1.0, 2.0], gamma=0.25).K.tolist() == [17.0, 18.0]
    assert make(L=0.0, gamma=0.5).K.tolist() == [4.0, 4.0]
    assert make(L=3.0, gamma=2.0).K.tolist() == [3.25, 3.25]


def test_integer_inputs_become_float_state_and_bounds():
    """Integer q0/qd0 and bounds are stored as floats: the nominal robot integrates and the bounds can be changed in
    place (read every tick) with fractional values."""
    ctl = ConstrainedNric(MODEL, mode='enr_bounds', **dict(GAINS, q0=[0, 1], qd0=[1, 0], enr_bound=(1, 1),
                                                            enr_lower=[-1, -1], tau_a_bound=(5, 5),
                                                            tau_a_lower=(-5, -5), phi_bound=(1, 1),
                                                            phi_lower=(-1, -1), torque_limit=(100, 100)))
    for a in (ctl.q_n, ctl.qd_n, ctl.enr_lower, ctl.enr_upper, ctl.tau_a_lower, ctl.tau_a_upper, ctl.phi_lower,
              ctl.phi_upper, ctl.torque_limit):
        assert a.dtype == np.float64
    ctl.enr_upper[0] = 0.25
    ctl.enr_lower[1] = -0.75
    ctl.step(*MEAS)
    h = hand(q_n=np.array([0.0, 1.0]), qd_n=np.array([1.0, 0.0]))
    _, _, _, l, u = ctl.qp_matrices()
    assert u[0] == pytest.approx((0.25 - h['p'][0]) / DT ** 2, rel=1e-12)
    assert l[1] == pytest.approx((-0.75 - h['p'][1]) / DT ** 2, rel=1e-12)
    assert ctl.q_n.tolist() == pytest.approx([0.0 + DT * ctl.qd_n[0], 1.0 + DT * ctl.qd_n[1]], rel=1e-12)


def test_solver_settings():
    """The ProxSuite QP: eps_abs (1e-9 by default), eps_rel 0, max_iter (1000), quiet, no timings, warm start."""
    for mode in ('enr_bounds', 'torque_limit'):
        s = make(mode).qp.settings
        assert s.eps_abs == 1e-9 and s.eps_rel == 0.0 and s.max_iter == 1000
        assert s.verbose is False and s.compute_timings is False
        assert s.initial_guess == proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        s = make(mode, eps_abs=1e-7, max_iter=50).qp.settings
        assert s.eps_abs == 1e-7 and s.max_iter == 50
        assert make(mode).qp.model.dim == (4 if mode == 'torque_limit' else 2)
        assert make(mode).qp.model.n_eq == 0 and make(mode).qp.model.n_in == (4 if mode == 'torque_limit' else 2)
    assert make('nric').qp is None


# --------------------------------------------------------------------------------------------------------------
# The law, reset, advance_nominal

def test_nric_step_by_hand_and_the_nominal_robot():
    """nric: tau = tau_c + tau_a of (9), (2); semi-implicit Euler qd_n += dt qdd, q_n += dt qd_n; no solve."""
    ctl = make('nric')
    out = ctl.step(*MEAS)
    h = hand()
    np.testing.assert_allclose(out.phi_n, h['phi'], rtol=1e-13)
    np.testing.assert_allclose(out.qdd, h['qdd_free'], rtol=1e-13)
    np.testing.assert_allclose(out.tau_a, h['tau_a'], rtol=1e-13)
    np.testing.assert_allclose(out.tau_c, h['tau_c'], rtol=1e-13)
    np.testing.assert_allclose(out.tau, h['tau_c'] + h['tau_a'], rtol=1e-13)
    np.testing.assert_allclose(out.e_nr, h['e'], rtol=1e-13)
    assert out.status == 'none' and out.solve_time == 0.0 and type(out.solve_time) is float
    assert not out.fallback and not out.clamped
    assert out.gtmu.tolist() == [0.0, 0.0] and out.lam.tolist() == [0.0, 0.0]
    assert (ctl.fallback_count, ctl.clamp_count, ctl.solve_count) == (0, 0, 0)
    qd1 = QD0 + DT * h['qdd_free']
    np.testing.assert_allclose(ctl.qd_n, qd1, rtol=1e-13)
    np.testing.assert_allclose(ctl.q_n, Q0 + DT * qd1, rtol=1e-13)


def test_advance_nominal_holds_the_last_acceleration():
    """advance_nominal(h): qd_n += h qdd (the last step's), q_n += h qd_n; h = 0 changes nothing; h < 0 goes back."""
    ctl = make('nric')
    qdd = ctl.step(*MEAS).qdd
    q1, qd1 = ctl.q_n.copy(), ctl.qd_n.copy()
    ctl.advance_nominal(0.0)
    assert ctl.q_n.tolist() == q1.tolist() and ctl.qd_n.tolist() == qd1.tolist()
    ctl.advance_nominal(1.0)
    qd2 = qd1 + 1.0 * qdd
    np.testing.assert_allclose(ctl.qd_n, qd2, rtol=1e-13)
    np.testing.assert_allclose(ctl.q_n, q1 + 1.0 * qd2, rtol=1e-13)
    ctl.advance_nominal(-0.25)
    qd3 = qd2 - 0.25 * qdd
    np.testing.assert_allclose(ctl.qd_n, qd3, rtol=1e-13)
    np.testing.assert_allclose(ctl.q_n, q1 + qd2 - 0.25 * qd3, rtol=1e-13)


@pytest.mark.parametrize('h, shown', [(math.nan, 'nan'), (math.inf, 'inf'), (-math.inf, '-inf')])
def test_advance_nominal_refuses_a_non_finite_h(h, shown):
    """A non-finite h is refused and leaves the nominal robot where it was."""
    ctl = make('nric')
    with pytest.raises(ValueError, match=rf'^C-NRIC: advance_nominal needs a finite h, got {shown}$'):
        ctl.advance_nominal(h)
    assert ctl.q_n.tolist() == Q0.tolist() and ctl.qd_n.tolist() == QD0.tolist()


def test_reset_puts_the_nominal_robot_at_rest_or_at_the_given_velocity():
    """reset(q0): q_n = q0, qd_n = 0 and the held acceleration 0 (advance_nominal then does not move it);
    reset(q0, qd0): qd_n = qd0."""
    ctl = make('nric')
    for _ in range(3):
        ctl.step(*MEAS)
    ctl.reset([0.4, -0.3])
    assert ctl.q_n.tolist() == [0.4, -0.3] and ctl.qd_n.tolist() == [0.0, 0.0]
    ctl.advance_nominal(0.5)
    assert ctl.q_n.tolist() == [0.4, -0.3] and ctl.qd_n.tolist() == [0.0, 0.0]
    ctl.step(*MEAS)
    ctl.reset(np.array([0.1, 0.2]), qd0=[0.5, -1.0])
    assert ctl.q_n.tolist() == [0.1, 0.2] and ctl.qd_n.tolist() == [0.5, -1.0]
    ctl.advance_nominal(0.5)
    assert ctl.qd_n.tolist() == [0.5, -1.0]
    np.testing.assert_allclose(ctl.q_n, [0.1 + 0.25, 0.2 - 0.5], rtol=1e-15)
    # after a reset the law starts from the new state
    out = ctl.step(*MEAS)
    np.testing.assert_allclose(out.e_nr, np.array([0.35, -0.3]) - Q_R, rtol=1e-13)


@pytest.mark.parametrize('dt, shown', [(0.0, '0.0'), (-0.01, '-0.01'), (math.inf, 'inf'), (math.nan, 'nan')])
def test_step_refuses_a_bad_period(dt, shown):
    """step(dt=...) must be finite and > 0, with the message naming the value."""
    for mode in ('nric', 'enr_bounds'):
        with pytest.raises(ValueError, match=rf'^C-NRIC: step dt must be finite and > 0, got {shown}$'):
            make(mode).step(*MEAS, dt=dt)


def test_step_with_another_period_predicts_and_integrates_over_it():
    """step(dt=h): the prediction p = e + h e' and the box (e_hi - p)/h^2, a = K h (1 + L_p h), and the nominal
    robot advanced by h; the next default step uses the constructor's dt again."""
    h2 = 0.02
    ctl = make('enr_bounds', enr_bound=[0.06, 0.1])
    out = ctl.step(*MEAS, dt=h2)
    h = hand(dt=h2)
    _, _, _, l, u = ctl.qp_matrices()
    np.testing.assert_allclose(l, (-np.array([0.06, 0.1]) - h['p']) / h2 ** 2, rtol=1e-12)
    np.testing.assert_allclose(u, (np.array([0.06, 0.1]) - h['p']) / h2 ** 2, rtol=1e-12)
    np.testing.assert_allclose(ctl.qd_n, QD0 + h2 * out.qdd, rtol=1e-12)
    np.testing.assert_allclose(ctl.q_n, Q0 + h2 * ctl.qd_n, rtol=1e-12)
    tl = make('torque_limit', tau_a_bound=[5.0, 5.0])
    tl.step(*MEAS, dt=h2)
    _, _, _, l, u = tl.qp_matrices()
    b = K * (h['ed'] + LP * h['p'])
    a = K * h2 * (1.0 + LP * h2)
    np.testing.assert_allclose(l[:2], (-5.0 - b) / a, rtol=1e-12)
    np.testing.assert_allclose(u[:2], (5.0 - b) / a, rtol=1e-12)
    q1, qd1 = tl.q_n.copy(), tl.qd_n.copy()
    out = tl.step(*MEAS)
    np.testing.assert_allclose(tl.qd_n, qd1 + DT * out.qdd, rtol=1e-12)


# --------------------------------------------------------------------------------------------------------------
# The QPs as built and solved

def test_enr_bounds_qp_by_hand():
    """(14), (21)-(22): H = M, g = -M qdd_free, box (e_lo - p)/dt^2 .. (e_hi - p)/dt^2; diagonal M: qdd* is
    qdd_free clipped to the box, G^T mu* = M (qdd_free - qdd*); the robot gets tau_c of (9)."""
    ctl = make('enr_bounds', enr_bound=[0.06, 0.1])
    out = ctl.step(*MEAS)
    h = hand()
    H, g, C, l, u = ctl.qp_matrices()
    np.testing.assert_array_equal(H, np.diag(M_DIAG))
    np.testing.assert_array_equal(C, np.eye(2))
    np.testing.assert_allclose(g, -M_DIAG * h['qdd_free'], rtol=1e-13)
    np.testing.assert_allclose(l, (-np.array([0.06, 0.1]) - h['p']) / DT ** 2, rtol=1e-12)
    np.testing.assert_allclose(u, (np.array([0.06, 0.1]) - h['p']) / DT ** 2, rtol=1e-12)
    qdd = np.clip(h['qdd_free'], l, u)
    assert qdd[1] == l[1]                                               # joint 2 held at its lower bound
    np.testing.assert_allclose(out.qdd, qdd, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out.gtmu, M_DIAG * (h['qdd_free'] - qdd), rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(out.tau_c, h['tau_c'], rtol=1e-13)
    np.testing.assert_allclose(out.tau, h['tau_c'] + h['tau_a'], rtol=1e-13)
    assert out.status == 'solved' and not out.fallback and ctl.solve_count == 1
    assert 0.0 <= out.solve_time < 1.0 and type(out.solve_time) is float
    np.testing.assert_allclose(ctl.qd_n, QD0 + DT * out.qdd, rtol=1e-12)


def lambda_box(phi, lo_b, up_b):
    """(26) with lambda in [0, 1], per joint as in the module doc."""
    lo, hi = np.zeros(len(phi)), np.ones(len(phi))
    for i, f in enumerate(phi):
        if f > 0:
            lo[i], hi[i] = max(0.0, 1.0 - up_b[i] / f), min(1.0, 1.0 - lo_b[i] / f)
        elif f < 0:
            lo[i], hi[i] = max(0.0, 1.0 - lo_b[i] / f), min(1.0, 1.0 - up_b[i] / f)
    return lo, hi


@pytest.mark.parametrize('c_after', [None, 0.05])
def test_torque_limit_qp_by_hand(c_after):
    """(24)-(26): H = [[M, M Phi], [Phi M, Phi M Phi + c I]], g = [-M qdd_free; -Phi M qdd_free], the tau_a box
    (tau_lo - b)/a .. (tau_hi - b)/a with b = K (v + L_p p), a = K dt (1 + L_p dt), the lambda box; solution = the
    KKT point, tau_c of (23). A lambda cost c changed after construction is the one used (default 1e-3)."""
    ctl = make('torque_limit', tau_a_bound=[5.0, 6.0], tau_a_lower=[-4.0, -5.0], phi_bound=[0.5, 0.4],
               phi_lower=[-0.6, -0.5])
    c = 1e-3
    if c_after is not None:
        ctl.c = c = c_after
    out = ctl.step(*MEAS)
    h = hand()
    phi, m = h['phi'], np.diag(M_DIAG)
    H, g, C, l, u = ctl.qp_matrices()
    H_hand = np.block([[m, m * phi], [phi[:, None] * m, phi[:, None] * m * phi + c * np.eye(2)]])
    np.testing.assert_allclose(H, H_hand, rtol=1e-14, atol=0)
    np.testing.assert_array_equal(C, np.eye(4))
    np.testing.assert_allclose(g, np.concatenate([-m @ h['qdd_free'], -phi * (m @ h['qdd_free'])]), rtol=1e-14)
    b = K * (h['ed'] + LP * h['p'])
    a = K * DT * (1.0 + LP * DT)
    np.testing.assert_allclose(l[:2], (np.array([-4.0, -5.0]) - b) / a, rtol=1e-12)
    np.testing.assert_allclose(u[:2], (np.array([5.0, 6.0]) - b) / a, rtol=1e-12)
    lo, hi = lambda_box(phi, [-0.6, -0.5], [0.5, 0.4])
    np.testing.assert_allclose(l[2:], lo, rtol=1e-14)
    np.testing.assert_allclose(u[2:], hi, rtol=1e-14)
    x, z = box_qp(H_hand, g, l, u)
    assert out.status == 'solved'
    np.testing.assert_allclose(out.qdd, x[:2], rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(out.lam, x[2:], rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(out.gtmu, z[:2], rtol=1e-6, atol=1e-6)
    assert np.any(np.abs(z[:2]) > 1.0)                                  # a tau_a bound is active
    tau_c = m @ (QDD_D + (1.0 - out.lam) * phi) + NLE
    np.testing.assert_allclose(out.tau_c, tau_c, rtol=1e-12)
    np.testing.assert_allclose(out.tau, tau_c + h['tau_a'], rtol=1e-12)


def test_torque_limit_keeps_lambda_at_zero_when_nothing_is_active():
    """Wide bounds: lambda* = 0, qdd* = qdd_free, tau_c = M qdd_free + C qd + g (the torque_limit tau_c path)."""
    ctl = make('torque_limit', tau_a_bound=1e6, phi_bound=10.0)
    out = ctl.step(*MEAS)
    h = hand()
    np.testing.assert_allclose(out.lam, 0.0, atol=1e-9)
    np.testing.assert_allclose(out.qdd, h['qdd_free'], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(out.tau_c, h['tau_c'], rtol=1e-8)


# --------------------------------------------------------------------------------------------------------------
# Fallbacks and the actuator clamp

class _StubResults:
    def __init__(self, x, z, status):
        self.x, self.z = np.asarray(x, dtype=float), np.asarray(z, dtype=float)
        self.info = type('Info', (), {'status': status})()


class _StubQP:
    """Stands in for ctl.qp: whatever problem it gets, it answers the given results."""

    def __init__(self, x, z, status=proxqp.QPSolverOutput.PROXQP_SOLVED):
        self.results = _StubResults(x, z, status)
        self.updates = 0

    def update(self, **kw):
        self.updates += 1

    def solve(self):
        pass


def _assert_nric_fallback(ctl, out, status):
    h = hand()
    assert out.status == status and out.fallback
    np.testing.assert_allclose(out.qdd, h['qdd_free'], rtol=1e-13)
    np.testing.assert_allclose(out.tau_c, h['tau_c'], rtol=1e-13)
    np.testing.assert_allclose(out.tau, h['tau_c'] + h['tau_a'], rtol=1e-13)
    assert out.gtmu.tolist() == [0.0, 0.0] and out.lam.tolist() == [0.0, 0.0]
    np.testing.assert_allclose(ctl.qd_n, QD0 + DT * h['qdd_free'], rtol=1e-13)


@pytest.mark.parametrize('mode', ['enr_bounds', 'torque_limit'])
@pytest.mark.parametrize('bad', ['x', 'z'])
def test_a_non_finite_solution_falls_back_to_nric(mode, bad):
    """SOLVED but with a NaN in x or z: status non_finite_solution, NRIC law, counted (a solve happened)."""
    ctl = make(mode, enr_bound=0.06, tau_a_bound=5.0)
    nx = ctl.nx
    x, z = np.zeros(nx), np.zeros(nx)
    (x if bad == 'x' else z)[nx - 1] = math.nan
    ctl.qp = _StubQP(x, z)
    out = ctl.step(*MEAS)
    _assert_nric_fallback(ctl, out, 'non_finite_solution')
    assert (ctl.fallback_count, ctl.solve_count, ctl.qp.updates) == (1, 1, 1)


@pytest.mark.parametrize('mode', ['enr_bounds', 'torque_limit'])
def test_a_solver_status_other_than_solved_falls_back_and_is_reported_by_name(mode):
    """ProxSuite's status name (the enum member's name, e.g. PROXQP_PRIMAL_INFEASIBLE) is the tick's status."""
    ctl = make(mode, enr_bound=0.06, tau_a_bound=5.0)
    ctl.qp = _StubQP(np.ones(ctl.nx), np.ones(ctl.nx), proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE)
    out = ctl.step(*MEAS)
    _assert_nric_fallback(ctl, out, 'PROXQP_PRIMAL_INFEASIBLE')
    assert (ctl.fallback_count, ctl.solve_count) == (1, 1)


@pytest.mark.parametrize('mode', ['enr_bounds', 'torque_limit'])
def test_max_iter_reached_falls_back(mode):
    """The real solver stopped by max_iter = 1 on an active problem: PROXQP_MAX_ITER_REACHED, NRIC law; a second
    such tick counts again."""
    ctl = make(mode, enr_bound=[0.06, 0.1], tau_a_bound=5.0, max_iter=1)
    out = ctl.step(*MEAS)
    _assert_nric_fallback(ctl, out, 'PROXQP_MAX_ITER_REACHED')
    assert 0.0 <= out.solve_time < 1.0
    ctl.reset(Q0, QD0)
    out = ctl.step(*MEAS)
    assert out.status == 'PROXQP_MAX_ITER_REACHED' and (ctl.fallback_count, ctl.solve_count) == (2, 2)


@pytest.mark.parametrize('mode', ['enr_bounds', 'torque_limit'])
def test_bad_bounds_fall_back_without_a_solve(mode):
    """NaN in a bound: non_finite_problem; lower > upper: infeasible_bounds; no solve, counted, NRIC law."""
    ctl = make(mode, enr_bound=0.06, tau_a_bound=5.0)
    lo, up = (ctl.enr_lower, ctl.enr_upper) if mode == 'enr_bounds' else (ctl.tau_a_lower, ctl.tau_a_upper)
    up[1] = math.nan
    out = ctl.step(*MEAS)
    _assert_nric_fallback(ctl, out, 'non_finite_problem')
    assert (ctl.fallback_count, ctl.solve_count) == (1, 0)
    ctl.reset(Q0, QD0)
    lo[1], up[1] = 1.0, -1.0
    out = ctl.step(*MEAS)
    _assert_nric_fallback(ctl, out, 'infeasible_bounds')
    assert (ctl.fallback_count, ctl.solve_count) == (2, 0)
    ctl.reset(Q0, QD0)
    lo[1], up[1] = -5.0 if mode == 'torque_limit' else -0.06, 5.0 if mode == 'torque_limit' else 0.06
    assert ctl.step(*MEAS).status == 'solved' and (ctl.fallback_count, ctl.solve_count) == (2, 1)


def test_clamp_to_the_actuator_limits_and_its_counter():
    """tau = clip(tau_c + tau_a, -limit, limit) per joint, clamped only when a joint was cut, counted per tick;
    the limit array is read every tick."""
    h = hand()
    raw = h['tau_c'] + h['tau_a']                                       # [4.3, -12.35]
    ctl = make('nric', torque_limit=[5.0, 10.0])
    out = ctl.step(*MEAS)
    np.testing.assert_allclose(out.tau, [raw[0], -10.0], rtol=1e-13)
    assert out.clamped and ctl.clamp_count == 1
    ctl.reset(Q0, QD0)
    ctl.torque_limit[:] = [4.0, 20.0]
    out = ctl.step(*MEAS)
    np.testing.assert_allclose(out.tau, [4.0, raw[1]], rtol=1e-13)
    assert out.clamped and ctl.clamp_count == 2
    ctl.reset(Q0, QD0)
    ctl.torque_limit[:] = [4.3 + 1e-9, 12.35 + 1e-9]
    out = ctl.step(*MEAS)
    np.testing.assert_allclose(out.tau, raw, rtol=1e-13)
    assert not out.clamped and ctl.clamp_count == 2
    ctl.reset(Q0, QD0)
    out = ctl.step(Q_R, QD_R, np.array([math.nan, 0.0]), QD_D, QDD_D)    # a NaN command counts as clamped
    assert math.isnan(out.tau[0]) and out.clamped and ctl.clamp_count == 3


# --------------------------------------------------------------------------------------------------------------
# The lambda box (26) for phi bounds replaced after construction (read every tick, re-validated)

def _tl_with_phi(phi, **kw):
    """torque_limit controller whose phi_n is exactly `phi` at the first step (k_p = k_v = 1, q_n = qd_n = 0,
    q_d = phi, qd_d = 0: phi_n = -(0 + (0 - phi)) = phi)."""
    n = len(phi)
    model = DiagModel(np.ones(n), np.zeros(n))
    ctl = ConstrainedNric(model, dt=DT, mode='torque_limit', k_tau_a=1.0, lp=1.0, kv=1.0, kp=1.0,
                          tau_a_bound=1e3, **kw)
    meas = (np.zeros(n), np.zeros(n), np.array(phi, dtype=float), np.zeros(n), np.zeros(n))
    return ctl, meas


def _lam_rows(ctl, meas):
    out = ctl.step(*meas)
    n = ctl.n
    _, _, _, l, u = ctl.qp_matrices()
    return out, l[n:], u[n:]


def test_lambda_box_for_a_zero_phi_and_zero_bounds_raises_no_floating_point_error():
    """phi_i = 0 gives [0, 1] for that joint, with nonzero bounds (bound/0 inside) and with bounds of 0 (0/0
    inside): no divide-by-zero or invalid-value error even when numpy is set to raise them."""
    for zero_bound in (False, True):
        lower, upper = ([0.0, -0.2, -0.4], [0.0, 0.2, 0.3]) if zero_bound else ([-0.1, -0.2, -0.4], [0.1, 0.2, 0.3])
        ctl, meas = _tl_with_phi([0.0, 0.3, -0.5], phi_lower=lower, phi_bound=upper)
        with np.errstate(divide='raise', invalid='raise'), warnings.catch_warnings():
            warnings.simplefilter('error')
            out, lo, hi = _lam_rows(ctl, meas)
        assert out.phi_n[0] == 0.0 and out.status == 'solved'
        np.testing.assert_allclose(lo, [0.0, 1.0 - 0.2 / 0.3, 1.0 - (-0.4) / (-0.5)], rtol=1e-15)
        np.testing.assert_allclose(hi, [1.0, 1.0, 1.0], rtol=0)


@pytest.mark.parametrize('which', ['upper', 'lower', 'both'])
def test_lambda_box_with_phi_bounds_replaced_by_lists(which):
    """phi_upper / phi_lower may be replaced by plain sequences: the box is still (26)."""
    phi = [0.5, -0.4]
    ctl, meas = _tl_with_phi(phi, phi_bound=0.3)
    if which in ('upper', 'both'):
        ctl.phi_upper = [0.2, 0.1]
    if which in ('lower', 'both'):
        ctl.phi_lower = [-0.1, -0.3]
    up_b = [0.2, 0.1] if which != 'lower' else [0.3, 0.3]
    lo_b = [-0.1, -0.3] if which != 'upper' else [-0.3, -0.3]
    out, lo, hi = _lam_rows(ctl, meas)
    assert out.status == 'solved'
    exp_lo, exp_hi = lambda_box(phi, lo_b, up_b)
    np.testing.assert_allclose(lo, exp_lo, rtol=1e-15)
    np.testing.assert_allclose(hi, exp_hi, rtol=1e-15)


@pytest.mark.parametrize('as_list', [False, True])
def test_lambda_box_with_replaced_phi_bounds_not_containing_zero(as_list):
    """Bounds set after construction with lower > 0 (not re-checked by the constructor): the box is still the
    per-joint formula of the module doc, whose upper end is then below 1."""
    phi = [0.5, 0.8]
    ctl, meas = _tl_with_phi(phi, phi_bound=0.6)
    lo_b, up_b = [0.1, 0.2], [0.6, 0.6]
    ctl.phi_lower = list(lo_b) if as_list else np.array(lo_b)
    ctl.phi_upper = list(up_b) if as_list else np.array(up_b)
    out, lo, hi = _lam_rows(ctl, meas)
    np.testing.assert_allclose(lo, [0.0, 1.0 - 0.6 / 0.8], rtol=1e-15)
    np.testing.assert_allclose(hi, [1.0 - 0.1 / 0.5, 1.0 - 0.2 / 0.8], rtol=1e-15)
    # and back to valid bounds (re-validated): the box is again the one with upper end 1
    ctl.phi_lower = np.array([-0.6, -0.6]) if not as_list else [-0.6, -0.6]
    ctl.reset(np.zeros(2))
    out, lo, hi = _lam_rows(ctl, meas)
    np.testing.assert_allclose(lo, [0.0, 1.0 - 0.6 / 0.8], rtol=1e-15)
    np.testing.assert_allclose(hi, [1.0, 1.0], rtol=0)
