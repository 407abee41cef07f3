"""C-NRIC (controllers/cnric.py) on a 6-joint serial arm: nominal 'CAD' model in the controller, a
'true' model with perturbed masses as the plant, integrated with RK4 at 2 kHz (zero-order hold)."""
import math
import time

import numpy as np
import pytest
from proxsuite import proxqp

from dob_control_ros.controllers.cnric import (PAPER_ENR_BOUND, PAPER_PHI_BOUND, PAPER_TAU_A_BOUND,
                                                CnricOutput, ConstrainedNric)
from dob_control_ros.models.pinocchio_model import PinocchioModel

DT = 1.0 / 2000.0
# Reflected motor inertia (harmonic drive ~100:1): without it the paper's 132 N m s/rad damping on a
# bare wrist link would be unstable at 2 kHz (K dt / M must stay well below 2).
ARMATURE = np.array([0.6, 0.6, 0.3, 0.1, 0.1, 0.1])

AXES = ('0 0 1', '0 1 0', '0 1 0', '0 0 1', '0 1 0', '0 0 1')
ORIGINS = ('0 0 0.1', '0 0 0.15', '0 0 0.3', '0 0 0.25', '0 0 0.05', '0 0 0.05')
MASSES = (3.0, 2.5, 1.5, 0.8, 0.5, 0.3)
COMS = (0.05, 0.15, 0.12, 0.03, 0.03, 0.02)
LENGTHS = (0.1, 0.3, 0.25, 0.06, 0.06, 0.04)


def arm_urdf(mass_scale=(1.0,) * 6, com_shift=0.0):
    links, joints = ['<link name="base"/>'], []
    parent = 'base'
    for i in range(6):
        m = MASSES[i] * mass_scale[i]
        r, h = 0.04, LENGTHS[i]
        ixx = m * (3 * r * r + h * h) / 12.0
        izz = m * r * r / 2.0
        links.append(
            f'<link name="link{i + 1}"><inertial><origin xyz="0 0 {COMS[i] + com_shift!r}"/>'
            f'<mass value="{m!r}"/><inertia ixx="{ixx!r}" iyy="{ixx!r}" izz="{izz!r}" ixy="0" ixz="0" '
            f'iyz="0"/></inertial></link>')
        joints.append(
            f'<joint name="j{i + 1}" type="revolute"><parent link="{parent}"/><child link="link{i + 1}"/>'
            f'<origin xyz="{ORIGINS[i]}"/><axis xyz="{AXES[i]}"/>'
            f'<limit lower="-6" upper="6" effort="500" velocity="10"/></joint>')
        parent = f'link{i + 1}'
    return '<?xml version="1.0"?><robot name="arm6">' + ''.join(links) + ''.join(joints) + '</robot>'


def make_model(mass_scale=(1.0,) * 6, com_shift=0.0, armature_scale=1.0):
    model = PinocchioModel.from_urdf_string(arm_urdf(mass_scale, com_shift))
    model.model.armature = ARMATURE * armature_scale
    return model


NOMINAL = make_model()
TRUE = make_model(mass_scale=(1.05, 1.06, 1.08, 1.1, 0.92, 1.1), com_shift=0.003, armature_scale=1.03)

Q0 = np.array([0.0, 0.3, 0.6, 0.0, 0.4, 0.0])
AMP = np.array([0.4, 0.3, -0.3, 0.5, 0.3, 0.6])
W = np.array([1.0, 1.3, 1.1, 1.5, 1.7, 2.0])


def traj_free(t):
    """Smooth, starts at rest: q = Q0 + AMP (1 - cos w t)."""
    return Q0 + AMP * (1 - np.cos(W * t)), AMP * W * np.sin(W * t), AMP * W ** 2 * np.cos(W * t)


# Obstacle: joint 2 pushes into a stiff joint-space spring beyond Q_OBS; the desired joint 2 keeps
# moving deeper (ramp 0 -> 0.6 rad over 2 s, obstacle at 0.2 rad above Q0).
K_OBS = 5000.0
J_OBS = 1
Q_OBS = Q0[J_OBS] + 0.2
T_RAMP = 2.0


def traj_block(t):
    q, qd, qdd = Q0.copy(), np.zeros(6), np.zeros(6)
    tt = min(t, T_RAMP)
    s = math.pi / T_RAMP
    q[J_OBS] += 0.3 * (1 - math.cos(s * tt))
    if t < T_RAMP:
        qd[J_OBS] = 0.3 * s * math.sin(s * tt)
        qdd[J_OBS] = 0.3 * s * s * math.cos(s * tt)
    return q, qd, qdd


def spring(q):
    f = np.zeros(6)
    if q[J_OBS] > Q_OBS:
        f[J_OBS] = -K_OBS * (q[J_OBS] - Q_OBS)
    return f


def rk4(q, qd, tau, ext, h):
    def f(x, v):
        return v, TRUE.forward_dynamics(x, v, tau + ext(x))
    k1q, k1v = f(q, qd)
    k2q, k2v = f(q + 0.5 * h * k1q, qd + 0.5 * h * k1v)
    k3q, k3v = f(q + 0.5 * h * k2q, qd + 0.5 * h * k2v)
    k4q, k4v = f(q + h * k3q, qd + h * k3v)
    return (q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q), qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))


def run(mode, traj, duration, ext=lambda q: np.zeros(6), **kw):
    q_d0, _, _ = traj(0.0)
    ctl = ConstrainedNric(NOMINAL, dt=DT, mode=mode, q0=q_d0, **kw)
    q, qd = q_d0.copy(), np.zeros(6)
    log = {k: [] for k in ('t', 'q', 'qd', 'qdes', 'tau', 'tau_a', 'e_nr', 'gtmu', 'lam', 'phi', 'ext',
                           'status', 'qn', 'qdn')}
    for k in range(int(round(duration / DT))):
        t = k * DT
        q_d, qd_d, qdd_d = traj(t)
        out = ctl.step(q, qd, q_d, qd_d, qdd_d)
        for key, val in (('t', t), ('q', q), ('qd', qd), ('qdes', q_d), ('tau', out.tau),
                         ('tau_a', out.tau_a), ('e_nr', out.e_nr), ('gtmu', out.gtmu), ('lam', out.lam),
                         ('phi', out.phi_n), ('ext', ext(q)), ('status', out.status),
                         ('qn', ctl.q_n.copy()), ('qdn', ctl.qd_n.copy())):
            log[key].append(val)
        q, qd = rk4(q, qd, out.tau, ext, DT)
    return ctl, {k: np.array(v) for k, v in log.items()}


@pytest.fixture(scope='module')
def free_runs():
    return run('nric', traj_free, 3.0), run('enr_bounds', traj_free, 3.0)


@pytest.fixture(scope='module')
def block_runs():
    return (run('nric', traj_block, 2.0, ext=spring), run('enr_bounds', traj_block, 2.0, ext=spring),
            run('torque_limit', traj_block, 2.0, ext=spring))


def test_free_motion_tracking_and_zero_multipliers(free_runs):
    (c0, nric), (c1, enr) = free_runs
    after = nric['t'] >= 0.5
    err = nric['q'][after] - nric['qdes'][after]
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    assert np.all(rms < 1e-3), rms
    assert np.all(np.abs(enr['e_nr']) < 0.5 * PAPER_ENR_BOUND)      # bounds never approached
    assert np.all(enr['status'] == 'solved') and c1.fallback_count == 0
    # mu* = 0: ProxSuite returns inactive multipliers at (numerical) zero.
    assert np.max(np.abs(enr['gtmu'])) < 1e-9
    # Same torques as NRIC: the QP returns qdd_free to its eps_abs = 1e-9.
    assert np.max(np.abs(enr['tau'] - nric['tau'])) < 1e-6


def test_obstacle_nric_grows_enr_bounded(block_runs):
    (_, nric), (ce, enr), _ = block_runs
    blocked = nric['q'][:, J_OBS] > Q_OBS + 1e-3
    assert blocked.sum() > 1000
    # NRIC: |tau_a| keeps growing while blocked (q_d keeps moving deeper).
    idx = np.flatnonzero(blocked)
    samples = np.abs(nric['tau_a'][idx[::250], J_OBS])
    assert np.all(np.diff(samples) > 0), samples
    # enr_bounds: |e_nr| <= 0.005 + tol. The bound is enforced on the prediction (20)
    # q_r[k+1] ~ q_r + dt qd_r, whose error is dt^2 |qdd_r| / 2 ~ 2.5e-7 * 200 / 2 ~ 3e-5 rad at
    # the impact; 1e-4 rad covers it (plus the solver's eps 1e-9 on qdd, i.e. 2.5e-16 rad).
    assert np.max(np.abs(enr['e_nr'])) <= PAPER_ENR_BOUND + 1e-4
    assert np.any(np.abs(enr['gtmu'][:, J_OBS]) > 1.0)               # the constraint worked
    assert ce.fallback_count == 0
    f_nric = np.max(np.abs(nric['ext'][:, J_OBS]))
    f_enr = np.max(np.abs(enr['ext'][:, J_OBS]))
    assert f_enr < 0.25 * f_nric, (f_enr, f_nric)
    assert f_enr < 80.0, f_enr                  # measured 59 N m vs NRIC 540 N m


def test_torque_limit_mode(block_runs):
    _, (_, enr), (ct, tl) = block_runs
    lim = np.array(PAPER_TAU_A_BOUND)
    assert ct.fallback_count == 0 and np.all(tl['status'] == 'solved')
    # (25) holds on the one-step prediction exactly; the realised tau_a differs from it by
    # K (qd_r[k] - qd_r[k-1]) + K L_p (q_r[k] - q_r[k-1] - dt qd_r[k-1]) (qd_r[k+1] ~ qd_r in the
    # prediction): check both.
    K, lp = ct.K, ct.lp
    dq, qd = tl['q'], tl['qd']
    pred_err = K * (qd[1:] - qd[:-1]) + K * lp * (dq[1:] - dq[:-1] - DT * qd[:-1])
    tau_a_pred = tl['tau_a'][1:] + pred_err
    assert np.all(np.abs(tau_a_pred) <= lim + 1e-5), np.max(np.abs(tau_a_pred) - lim)
    over = np.max(np.abs(tl['tau_a']) - lim)
    # Realised: at the impact joint 2's velocity jumps by ~0.012 rad/s within one tick, which the
    # prediction qd_r[k+1] ~ qd_r[k] cannot see: K dqd ~ 1.5 N m over the bound (measured 1.53).
    assert over <= 2.0, over
    phi_mod = (1 - tl['lam']) * tl['phi']
    assert np.all(np.abs(phi_mod) <= np.array(PAPER_PHI_BOUND) + 1e-6)
    assert np.all(tl['lam'] >= -1e-7) and np.all(tl['lam'] <= 1 + 1e-7)   # solver eps
    assert np.max(tl['lam']) > 0.5                                        # it was active
    assert np.max(np.abs(tl['ext'][:, J_OBS])) < np.max(np.abs(enr['ext'][:, J_OBS]))


def _kkt_check(ctl, q_r, qd_r, q_d, qd_d, qdd_d):
    m = ctl.model.mass_matrix(ctl.q_n)
    nle = ctl.model.nonlinear_effects(ctl.q_n, ctl.qd_n)
    out = ctl.step(q_r, qd_r, q_d, qd_d, qdd_d)
    assert out.status == 'solved'
    res = ctl.qp.results
    n = ctl.n
    H, g, C, l, u = ctl.qp_matrices()
    x, z = res.x.copy(), res.z.copy()
    # (5) in ProxSuite form, mu = [max(z,0); max(-z,0)] >= 0 for G = [C; -C], h = [u; -l].
    mu_up, mu_lo = np.maximum(z, 0), np.maximum(-z, 0)
    assert np.allclose(H @ x + g + C.T @ (mu_up - mu_lo), 0, atol=1e-6 * (1 + np.abs(g).max()))
    assert np.all(C @ x <= u + 1e-7) and np.all(C @ x >= l - 1e-7)
    # (6) complementarity, to the solver's eps (1e-9) times the multiplier size
    tol = 1e-8 * (1 + np.abs(z).max())
    assert np.all(np.abs(mu_up * (C @ x - u)) <= tol) and np.all(np.abs(mu_lo * (l - C @ x)) <= tol)
    # (17)/(27) first row (times M_n): M_n qdd* + C_n qd_n + g_n = tau_c - G^T mu*
    rhs = out.tau_c - out.gtmu
    assert np.allclose(m @ out.qdd + nle, rhs, atol=1e-6 * (1 + np.abs(rhs).max()))
    if ctl.mode == 'torque_limit':
        # (27) second row: c lambda* = diag(phi) G_1^T mu_1 - G_2^T mu_2
        assert np.allclose(ctl.c * out.lam, out.phi_n * z[:n] - z[n:], atol=1e-6)
    # Cold solve of the same QP equals the warm-started one.
    cold = proxqp.dense.QP(ctl.nx, 0, ctl.nx)
    cold.settings.eps_abs = 1e-12
    cold.settings.eps_rel = 0.0
    cold.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
    cold.init(H, g, None, None, C, l, u)
    cold.solve()
    assert cold.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
    assert np.max(np.abs(cold.results.x - x)) <= 1e-8, np.max(np.abs(cold.results.x - x))
    return out


@pytest.mark.parametrize('mode', ['enr_bounds', 'torque_limit'])
def test_kkt_and_warm_equals_cold(mode):
    q_d, qd_d, qdd_d = traj_block(1.2)
    ctl = ConstrainedNric(NOMINAL, dt=DT, mode=mode, q0=q_d - 0.01, qd0=np.full(6, 0.05))
    active = False
    for k in range(20):
        # real robot held behind the nominal one: constraints become active.
        q_r = q_d - 0.02 - 0.001 * k
        out = _kkt_check(ctl, q_r, np.zeros(6), q_d, qd_d, qdd_d)
        active |= bool(np.any(np.abs(out.gtmu) > 1e-3))
    assert active


def test_bad_parameters():
    bad = [dict(kp=0.0), dict(kv=-1.0), dict(lp=(1.0,) * 5), dict(k_tau_a=0.0), dict(L=1.0, gamma=0.0),
           dict(L=1.0, gamma=-2.0), dict(enr_bound=0.001, enr_lower=0.002), dict(tau_a_bound=(1.0,) * 5),
           dict(phi_bound=np.full(6, 0.1), phi_lower=np.full(6, 0.2)), dict(mode='bogus'), dict(dt=0.0),
           dict(c=0.0), dict(torque_limit=-1.0), dict(kp=(20.0,) * 7)]
    for kw in bad:
        with pytest.raises(ValueError):
            ConstrainedNric(NOMINAL, **kw)
    ctl = ConstrainedNric(NOMINAL, L=2.0, gamma=0.5)
    assert np.allclose(ctl.K, 6.0)


@pytest.mark.parametrize('corrupt', ['lower_gt_upper', 'nan'])
def test_infeasible_falls_back_to_nric(corrupt):
    ctl = ConstrainedNric(NOMINAL, dt=DT, mode='enr_bounds', q0=Q0)
    ref = ConstrainedNric(NOMINAL, dt=DT, mode='nric', q0=Q0)
    q_d, qd_d, qdd_d = traj_free(0.3)
    out = ctl.step(Q0, np.zeros(6), q_d, qd_d, qdd_d)
    assert not out.fallback and ctl.fallback_count == 0
    ref.step(Q0, np.zeros(6), q_d, qd_d, qdd_d)
    if corrupt == 'nan':
        ctl.enr_upper[2] = math.nan
    else:
        ctl.enr_lower[2], ctl.enr_upper[2] = 0.01, -0.01     # bypasses the constructor's check
    for k in range(3):
        out = ctl.step(Q0, np.zeros(6), q_d, qd_d, qdd_d)
        o_ref = ref.step(Q0, np.zeros(6), q_d, qd_d, qdd_d)
        assert out.fallback and out.status in ('infeasible_bounds', 'non_finite_problem')
        assert np.allclose(out.tau, o_ref.tau, atol=1e-6) and np.all(out.gtmu == 0)
    assert ctl.fallback_count == 3


def test_torque_clamp_counted():
    ctl = ConstrainedNric(NOMINAL, dt=DT, mode='nric', q0=Q0, torque_limit=1.0)
    out = ctl.step(Q0 - 0.1, np.zeros(6), Q0, np.zeros(6), np.zeros(6))
    assert out.clamped and ctl.clamp_count == 1 and np.all(np.abs(out.tau) <= 1.0)


# ---------------------------------------------------------------------------------------------------
# The optimized step against the straightforward one it replaced (kept here verbatim).

def _step_reference(self, q_r, qd_r, q_d, qd_d, qdd_d, dt=None):
    """ConstrainedNric.step as it was before its allocation-free rewrite (model.mass_matrix /
    nonlinear_effects, temporaries, np.all(np.isfinite(.)) checks, C passed to every update): the
    reference the optimized step must reproduce."""
    n = self.n
    if dt is None or dt == self.dt:
        dt, a_tau = self.dt, self._a
    else:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'C-NRIC: step dt must be finite and > 0, got {dt}')
        a_tau = self.K * dt * (1.0 + self.lp * dt)
    q_n, qd_n = self.q_n, self.qd_n
    m = self.model.mass_matrix(q_n)
    nle = self.model.nonlinear_effects(q_n, qd_n)          # C_n qd_n + g_n
    phi = -(self.kv * (qd_n - qd_d) + self.kp * (q_n - q_d))
    qdd_free = qdd_d + phi                                   # (16) = M^-1 (tau_c - C qd - g)
    e_nr = q_n - q_r
    ed_nr = qd_n - qd_r
    tau_a = self.K * (ed_nr + self.lp * e_nr)               # (2)
    # One-step prediction terms (19)-(20).
    p = e_nr + dt * ed_nr                                    # e_nr[k+1] = p + dt^2 qdd

    lam = np.zeros(n)
    gtmu = np.zeros(n)
    status, solve_time, fallback = 'none', 0.0, False
    qdd = qdd_free
    if self.mode != 'nric':
        H, g, l, u = self._H, self._g, self._l, self._u
        if self.mode == 'enr_bounds':
            H[:, :] = m
            np.matmul(m, qdd_free, out=g)
            np.negative(g, out=g)
            np.subtract(self.enr_lower, p, out=l)
            l /= dt * dt
            np.subtract(self.enr_upper, p, out=u)
            u /= dt * dt
        else:
            mphi = m * phi                                   # M Phi (columns scaled)
            H[:n, :n] = m
            H[:n, n:] = mphi
            H[n:, :n] = mphi.T
            H[n:, n:] = phi[:, None] * mphi
            H[n:, n:] += self.c * np.eye(n)
            np.matmul(m, qdd_free, out=self._tmp)
            g[:n] = -self._tmp
            g[n:] = -phi * self._tmp
            b = self.K * (ed_nr + self.lp * p)               # predicted tau_a[k+1] = b + a qdd
            l[:n] = (self.tau_a_lower - b) / a_tau
            u[:n] = (self.tau_a_upper - b) / a_tau
            self._lambda_box(phi, l[n:], u[n:])
        if not (np.all(np.isfinite(l)) and np.all(np.isfinite(u)) and np.all(np.isfinite(H))
                and np.all(np.isfinite(g))):
            status, fallback = 'non_finite_problem', True
        elif np.any(l > u):
            status, fallback = 'infeasible_bounds', True
        else:
            self.qp.update(H=H, g=g, C=self._C, l=l, u=u)
            t0 = time.perf_counter()
            self.qp.solve()
            solve_time = time.perf_counter() - t0
            self.solve_count += 1
            res = self.qp.results
            if res.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
                status, fallback = str(res.info.status).split('.')[-1], True
            elif not (np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.z))):
                status, fallback = 'non_finite_solution', True
            else:
                status = 'solved'
                x, z = res.x, res.z
                qdd = x[:n].copy()
                gtmu = z[:n].copy()
                if self.mode == 'torque_limit':
                    lam = x[n:].copy()
        if fallback:
            self.fallback_count += 1
            qdd = qdd_free

    tau_c = m @ (qdd_d + (1.0 - lam) * phi) + nle            # (9) / (23)
    raw = tau_c + tau_a                                      # (10)
    tau = np.clip(raw, -self.torque_limit, self.torque_limit)
    clamped = bool(np.any(tau != raw))
    if clamped:
        self.clamp_count += 1
    # Nominal robot (17)/(27), semi-implicit Euler = prediction (19).
    qd_n += dt * qdd
    q_n += dt * qd_n
    return CnricOutput(tau=tau, tau_c=tau_c, tau_a=tau_a, e_nr=e_nr, gtmu=gtmu, lam=lam, qdd=qdd,
                       phi_n=phi, status=status, solve_time=solve_time, fallback=fallback,
                       clamped=clamped)


def _lambda_box_reference(self, phi, lo, hi):
    """ConstrainedNric._lambda_box before the rewrite (boolean masks)."""
    lo.fill(0.0)
    hi.fill(1.0)
    pos = phi > 0.0
    neg = phi < 0.0
    with np.errstate(divide='ignore', invalid='ignore'):
        r_hi = 1.0 - self.phi_upper / phi
        r_lo = 1.0 - self.phi_lower / phi
    lo[pos] = np.maximum(0.0, r_hi[pos])
    hi[pos] = np.minimum(1.0, r_lo[pos])
    lo[neg] = np.maximum(0.0, r_lo[neg])
    hi[neg] = np.minimum(1.0, r_hi[neg])


class _ReferenceCnric(ConstrainedNric):
    step = _step_reference
    _lambda_box = _lambda_box_reference


class _SharedSolver:
    """Stands in for the reference controller's ProxSuite QP. Two ProxSuite QP objects fed the same
    problems do not always agree to the last bit (measured: two outcome classes per fresh object,
    x differing by up to ~3e-9 at eps_abs 1e-9, apparently the alignment of the object's own
    buffers), so the reference does not get a QP of its own: update() checks that the problem it is
    given is, bit for bit, the one the optimized controller's QP holds (H, g, l, u just passed, and
    C = I kept from init()), solve() is a no-op and the results are that QP's."""

    def __init__(self, qp):
        self._qp = qp
        self.settings = qp.settings
        self.updates = 0

    @property
    def results(self):
        return self._qp.results

    def update(self, H=None, g=None, A=None, b=None, C=None, l=None, u=None):
        model = self._qp.model
        for name, given in (('H', H), ('g', g), ('C', C), ('l', l), ('u', u)):
            held = np.asarray(getattr(model, name))
            assert held.shape == given.shape and held.tobytes() == given.tobytes(), name
        self.updates += 1

    def solve(self):
        pass


class _GenericModel:
    """NOMINAL through the EulerLagrangeModel methods only (no pinocchio model/data): the generic path."""

    def __init__(self, inner):
        self._inner = inner
        self.dof = inner.dof

    def mass_matrix(self, q):
        return self._inner.mass_matrix(q)

    def nonlinear_effects(self, q, qd):
        return self._inner.nonlinear_effects(q, qd)


class _OverridingModel(PinocchioModel):
    def mass_matrix(self, q):
        return super().mass_matrix(q)


# Free motion (integer periods of 1 s: back at Q0, at rest) then the obstacle reference of traj_block.
T_FREE_FB = 1.0
W_FB = 2.0 * math.pi * np.array([1.0, 1.0, 1.0, 2.0, 2.0, 2.0]) / T_FREE_FB
AMP_FB = np.array([0.2, 0.15, -0.15, 0.2, 0.15, 0.2])


def traj_free_then_block(t):
    if t < T_FREE_FB:
        c, s = np.cos(W_FB * t), np.sin(W_FB * t)
        return Q0 + AMP_FB * (1 - c), AMP_FB * W_FB * s, AMP_FB * W_FB ** 2 * c
    return traj_block(t - T_FREE_FB)


OUT_ARRAYS = ('tau', 'tau_c', 'tau_a', 'e_nr', 'gtmu', 'lam', 'qdd', 'phi_n')
OUT_SCALARS = ('status', 'fallback', 'clamped')
TORQUE_LIMIT_EQ = np.array([60.0, 60.0, 30.0, 6.0, 3.0, 3.0])   # some ticks clamp


def _compare_closed_loop(mode, duration, model=NOMINAL, **kw):
    """Plant driven by the optimized controller; the reference controller (solver shared, see
    _SharedSolver) gets the same measurements. Every 397th tick is a missed sample (dt = 2 DT passed
    to step, the plant advances 2 DT), dt = DT is passed explicitly on every other tick, and ticks
    1500-1502 get lower > upper bounds (fallback). Outputs are compared at the end, which also shows
    that no returned array is overwritten by a later step."""
    q_d0, _, _ = traj_free_then_block(0.0)
    kw = dict(dict(dt=DT, mode=mode, q0=q_d0, torque_limit=TORQUE_LIMIT_EQ), **kw)
    fast = ConstrainedNric(model, **kw)
    ref = _ReferenceCnric(model, **kw)
    if ref.qp is not None:
        ref.qp = _SharedSolver(fast.qp)
    q, qd, t = q_d0.copy(), np.zeros(6), 0.0
    outs, refs, qps = [], [], []
    k = 0
    while t < duration:
        q_d, qd_d, qdd_d = traj_free_then_block(t)
        h = 2 * DT if k % 397 == 396 else DT
        sabotage = 1500 <= k <= 1502 and mode != 'nric'
        saved = []
        for c in (fast, ref):
            lo, up = (c.enr_lower, c.enr_upper) if mode == 'enr_bounds' else (c.tau_a_lower, c.tau_a_upper)
            saved.append((lo, up, lo[2], up[2]))
            if sabotage:
                lo[2], up[2] = 1.0, -1.0
        dt_arg = h if h != DT else (None if k % 2 else DT)
        out = fast.step(q, qd, q_d, qd_d, qdd_d, dt=dt_arg)
        o_ref = ref.step(q, qd, q_d, qd_d, qdd_d, dt=dt_arg)
        for lo, up, l2, u2 in saved:
            lo[2], up[2] = l2, u2
        outs.append(out)
        refs.append(o_ref)
        if mode != 'nric':
            qps.append(all(a.tobytes() == b.tobytes() for a, b in zip(fast.qp_matrices(), ref.qp_matrices())))
        q, qd = rk4(q, qd, out.tau, spring, h)
        t += h
        k += 1
    diff = {f: max(float(np.max(np.abs(getattr(a, f) - getattr(b, f)))) for a, b in zip(outs, refs))
            for f in OUT_ARRAYS}
    for f in OUT_SCALARS:
        assert [getattr(a, f) for a in outs] == [getattr(b, f) for b in refs], f
    for f in ('fallback_count', 'clamp_count', 'solve_count'):
        assert getattr(fast, f) == getattr(ref, f), f
    if mode != 'nric':
        assert ref.qp.updates == fast.solve_count
    bitwise = all(getattr(a, f).tobytes() == getattr(b, f).tobytes() for a, b in zip(outs, refs)
                  for f in OUT_ARRAYS)
    state = max(float(np.max(np.abs(fast.q_n - ref.q_n))), float(np.max(np.abs(fast.qd_n - ref.qd_n))))
    return fast, dict(ticks=k, diff=diff, qp_same=all(qps), state=state, bitwise=bitwise,
                      statuses=sorted(set(o.status for o in outs)))


@pytest.mark.parametrize('mode', ['nric', 'enr_bounds', 'torque_limit'])
def test_optimized_step_matches_reference_closed_loop(mode):
    ctl, r = _compare_closed_loop(mode, 2.2)
    assert ctl._pin is not None                    # the direct pinocchio path was the one tested
    assert r['ticks'] >= 2000
    for f in ('tau', 'e_nr', 'gtmu', 'lam'):
        assert r['diff'][f] <= 1e-9, (f, r)
    assert max(r['diff'].values()) <= 1e-9 and r['qp_same'] and r['state'] <= 1e-9, r
    # the run exercised what it should
    assert ctl.clamp_count > 0, r
    if mode != 'nric':
        assert ctl.fallback_count == 3 and 'infeasible_bounds' in r['statuses'], r
        assert ctl.solve_count == r['ticks'] - 3
    print(f'\n{mode}: {r["ticks"]} ticks, max |diff| {max(r["diff"].values()):.1e}, bitwise {r["bitwise"]}, '
          f'clamps {ctl.clamp_count}, fallbacks {ctl.fallback_count}')


@pytest.mark.parametrize('mode', ['enr_bounds', 'torque_limit'])
def test_optimized_step_matches_reference_generic_model(mode):
    ctl, r = _compare_closed_loop(mode, 0.8, model=_GenericModel(NOMINAL))
    assert ctl._pin is None
    assert max(r['diff'].values()) <= 1e-9 and r['qp_same'] and r['state'] <= 1e-9, r


def test_direct_pinocchio_path_only_for_unmodified_pinocchio_models():
    assert ConstrainedNric(NOMINAL)._pin is not None
    assert ConstrainedNric(_GenericModel(NOMINAL))._pin is None
    assert ConstrainedNric(_OverridingModel.from_urdf_string(arm_urdf()))._pin is None


def test_lambda_box_matches_reference():
    """Fast path (phi finite and != 0, bounds containing 0) and masked path, including zeros, signed
    zeros, tiny/huge/inf/NaN phi, zero and infinite bounds, and bounds changed in place after
    construction (re-validated: lower > 0 sends it to the masked path)."""
    rng = np.random.default_rng(7)
    ctl = ConstrainedNric(NOMINAL, dt=DT, mode='torque_limit', q0=Q0)
    special = np.array([0.0, -0.0, 1e-300, -1e-300, 1e300, np.inf, -np.inf, np.nan, 0.3, -0.2])
    bounds = [(ctl.phi_lower.copy(), ctl.phi_upper.copy()), (np.zeros(6), np.full(6, 0.5)),
              (np.full(6, -np.inf), np.full(6, np.inf)), (np.full(6, -0.1), np.zeros(6)),
              (np.full(6, 0.05), np.full(6, 0.5))]                      # last: lower > 0 (invalid)
    for lower, upper in bounds:
        ctl.phi_lower[:], ctl.phi_upper[:] = lower, upper
        for k in range(300):
            phi = rng.standard_normal(6) * 10.0 ** rng.uniform(-3, 3, 6)
            if k % 3:
                idx = rng.integers(0, 6, rng.integers(1, 3))
                phi[idx] = rng.choice(special, idx.size)
            lo, hi, lo_r, hi_r = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
            with np.errstate(over='ignore'):
                ctl._lambda_box(phi, lo, hi)
                _lambda_box_reference(ctl, phi, lo_r, hi_r)
            for a, b in ((lo, lo_r), (hi, hi_r)):
                same = np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b))
                assert same, (phi, lower, upper, a, b)


def test_non_finite_measurement_matches_reference():
    for mode in ('enr_bounds', 'torque_limit'):
        fast = ConstrainedNric(NOMINAL, dt=DT, mode=mode, q0=Q0, torque_limit=TORQUE_LIMIT_EQ)
        ref = _ReferenceCnric(NOMINAL, dt=DT, mode=mode, q0=Q0, torque_limit=TORQUE_LIMIT_EQ)
        ref.qp = _SharedSolver(fast.qp)
        for k in range(8):
            q_d, qd_d, qdd_d = traj_free(k * DT)
            q_r, qd_r = Q0 + 0.001 * k, np.full(6, 0.01)
            if k == 3:
                q_r = q_r.copy()
                q_r[1] = np.nan
            if k == 5:
                qd_r = qd_r.copy()
                qd_r[4] = np.inf
            outs = [c.step(q_r, qd_r, q_d, qd_d, qdd_d) for c in (fast, ref)]
            for f in OUT_ARRAYS:
                assert np.array_equal(getattr(outs[0], f), getattr(outs[1], f), equal_nan=True), (mode, k, f)
            for f in OUT_SCALARS:
                assert getattr(outs[0], f) == getattr(outs[1], f), (mode, k, f)
            if k in (3, 5):
                assert outs[0].status == 'non_finite_problem' and outs[0].clamped
        for f in ('fallback_count', 'clamp_count', 'solve_count'):
            assert getattr(fast, f) == getattr(ref, f), (mode, f)
        assert np.array_equal(fast.q_n, ref.q_n) and np.array_equal(fast.qd_n, ref.qd_n)


def test_outputs_do_not_alias_controller_buffers():
    for mode in ('nric', 'enr_bounds', 'torque_limit'):
        ctl = ConstrainedNric(NOMINAL, dt=DT, mode=mode, q0=Q0)
        q_d, qd_d, qdd_d = traj_free(0.3)
        a = ctl.step(Q0, np.zeros(6), q_d, qd_d, qdd_d)
        b = ctl.step(Q0, np.zeros(6), q_d, qd_d, qdd_d)
        bufs = [v for v in vars(ctl).values() if isinstance(v, np.ndarray)]
        arrays = [getattr(o, f) for o in (a, b) for f in OUT_ARRAYS]
        for i, x in enumerate(arrays):
            assert not any(np.shares_memory(x, buf) for buf in bufs), (mode, i)
            assert not any(np.shares_memory(x, y) for y in arrays[i + 1:]), (mode, i)


def test_missed_sample_catch_up_keeps_the_robots_aligned():
    """A controller that misses a state sample brings its nominal robot to the new sample's time
    (advance_nominal) before the law runs: with a real robot exactly on the nominal path, e_nr then stays
    at the discretisation level; without the catch-up it is off by ~ dt |q_n'| (reviewer's finding)."""
    dt = 0.5e-3
    ideal = ConstrainedNric(NOMINAL, dt=dt, mode='nric', q0=traj_free(0.0)[0])
    path = []
    ticks, skip = 900, 800
    for k in range(ticks):
        path.append((ideal.q_n.copy(), ideal.qd_n.copy()))
        ideal.step(ideal.q_n.copy(), ideal.qd_n.copy(), *traj_free(k * dt))

    def run_with_skip(catch_up):
        ctl = ConstrainedNric(NOMINAL, dt=dt, mode='nric', q0=traj_free(0.0)[0])
        e = {}
        for k in range(ticks):
            if k == skip:
                continue                                   # this sample never arrives
            if k == skip + 1 and catch_up:
                ctl.advance_nominal(dt)                    # gap 2 dt - the dt already advanced
            q_r, qd_r = path[k]
            e[k] = np.max(np.abs(ctl.step(q_r, qd_r, *traj_free(k * dt)).e_nr))
        return e

    with_catch_up, without = run_with_skip(True), run_with_skip(False)
    speed = np.max(np.abs(path[skip + 1][1]))
    assert speed > 0.1                                     # the robot is moving
    assert max(with_catch_up[k] for k in range(skip)) == 0.0
    assert with_catch_up[skip + 1] < 0.05 * dt * speed     # O(dt^2 q''): the held-acceleration error
    assert without[skip + 1] > 0.5 * dt * speed            # ~dt |q'| without it
    with pytest.raises(ValueError):
        ideal.advance_nominal(math.nan)


def test_infinite_bounds_are_refused():
    """An infinite bound made every QP non-finite and the controller silently ran NRIC (reviewer)."""
    with pytest.raises(ValueError, match='finite'):
        ConstrainedNric(NOMINAL, mode='enr_bounds', enr_bound=math.inf)
    with pytest.raises(ValueError, match='finite'):
        ConstrainedNric(NOMINAL, mode='torque_limit', tau_a_bound=[18.0, 18.0, 8.0, 8.0, 2.0, math.inf])
