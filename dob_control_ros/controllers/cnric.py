"""Constrained nonlinear robust internal-loop compensator, C-NRIC (seed 001, eqs. 2, 9-29). No ROS.

Two robots: the real one (measured q_r, qd_r) and a nominal one (q_n, qd_n) simulated here, in the
controller, on the nominal ("CAD") model.  Per control period dt:

    e_nd = q_n - q_d,   phi_n = -(k_v e_nd' + k_p e_nd)                                    (9)
    tau_c = M_n (qdd_d + phi_n) + C_n qd_n + g_n                                           (9)
    e_nr = q_n - q_r,   tau_a = (L + I/gamma^2)(e_nr' + L_p e_nr) = K (e_nr' + L_p e_nr)   (2)
    real robot:     M_r qdd_r + C_r qd_r + g_r = tau_c + tau_a + tau_ext                   (10)
    nominal robot:  M_n qdd*  + C_n qd_n + g_n = tau_c - G^T mu*                           (11), (17)

Sign check: tau_a > 0 when q_n > q_r, i.e. it pulls the real robot towards the nominal one, and
subtracting (10) from (11) gives the difference dynamics (28) with -tau_a on the right: the command
sent to the real robot is tau = tau_c + tau_a (then clamped to the actuator limits).

qdd_free = M_n^-1 (tau_c - C_n qd_n - g_n) = qdd_d + phi_n                                  (16)

The nominal robot is integrated by semi-implicit Euler, qd_n += dt qdd*, q_n += dt qd_n, which is
exactly the one-step prediction (19) used by the constraints:
    q_n[k+1]  = q_n + dt qd_n + dt^2 qdd,     qd_n[k+1] = qd_n + dt qdd
    q_r[k+1] ~= q_r + dt qd_r  (20),          qd_r[k+1] ~= qd_r  (no acceleration measured)
so  e_nr[k+1] = p + dt^2 qdd,  e_nr'[k+1] = v + dt qdd  with  p = q_n + dt qd_n - q_r - dt qd_r,
v = qd_n - qd_r.

Modes
-----
'nric'        qdd* = qdd_free, mu* = 0 (the plain NRIC).
'enr_bounds'  QP (14)-(15): min 1/2 |qdd - qdd_free|^2_{M_n}  s.t. (18) e_lo <= e_nr[k+1] <= e_hi,
              i.e. the box (21)-(22): (e_lo - p)/dt^2 <= qdd <= (e_hi - p)/dt^2.
              ProxSuite form: H = M_n, g = -M_n qdd_free, C = I, l, u = the box.
'torque_limit' QP (24)-(26) in x = (qdd, lambda) in R^2n, Phi = diag(phi_n):
              cost 1/2 |qdd - qdd_free + Phi lambda|^2_{M_n} + c/2 |lambda|^2
                 H = [[M, M Phi], [Phi M, Phi M Phi + c I]],  g = [-M qdd_free; -Phi M qdd_free]
              (25) on the predicted tau_a[k+1] = K (v + L_p p) + K dt (1 + L_p dt) qdd =: b + a qdd
                 with a_i = K_i dt (1 + L_p,i dt) > 0, a box on qdd:
                 (tau_lo - b)/a <= qdd <= (tau_hi - b)/a                       (G_1 rows)
              (26) phi_lo <= (1 - lambda_i) phi_i <= phi_hi, linear in lambda_i:
                 phi_i - phi_hi <= phi_i lambda_i <= phi_i - phi_lo; divided by |phi_i| (phi_i != 0)
                 it is a box on lambda_i; with the paper's "lambda in [0, 1]" (stated as implicitly
                 imposed, below (27)) imposed explicitly, lambda_i lies in
                   phi_i > 0: [max(0, 1 - phi_hi/phi_i), min(1, 1 - phi_lo/phi_i)]
                   phi_i < 0: [max(0, 1 - phi_lo/phi_i), min(1, 1 - phi_hi/phi_i)]
                   phi_i = 0: [0, 1]                                           (G_2 rows)
                 never empty because phi_lo <= 0 <= phi_hi (checked).  Explicit [0, 1] is needed:
                 when the tau_a box holds qdd, the cost would otherwise pick lambda outside [0, 1]
                 to move the (1 - lambda) phi_n target onto qdd.
              The nominal CTC becomes (23): tau_c = M_n (qdd_d + (1 - lambda*) phi_n) + C_n qd_n + g_n;
              it is also what the real robot receives.
So in both QP modes the constraints are a box on x: C = I (fixed), G = [I; -I], h = [u; -l].
ProxSuite's multiplier z of l <= C x <= u is mu_upper - mu_lower (z > 0: upper bound active), so
G^T mu* = C^T z = z and ProxSuite's stationarity H x + g + C^T z = 0 is (5).  Its first block
    M_n (qdd* - qdd_free + Phi lambda*) + z_1 = 0   <=>   M_n qdd* + C_n qd_n + g_n = tau_c^(23) - z_1
is the first row of (27) multiplied by M_n (and (17) for lambda = 0); the second block
    Phi M_n (qdd* - qdd_free + Phi lambda*) + c lambda* + z_2 = 0  <=>  c lambda* = Phi z_1 - z_2
is the second row of (27) with G_1^T mu_1 = z_1, G_2^T mu_2 = z_2.  z_1 (N m) is the generalized
constraint force on the nominal robot reported as ``gtmu`` (scaling of the rows of G does not change
it); the nominal robot integrates qdd*.

Seed notes: the paper gives Experiment 2's bounds with 5 values for the 6-joint Indy7
(tau_a 18, 18, 8, 8, 2 N m; phi 0.2 [1, 1, 1, 1, 2] rad/s^2); here joint 6 repeats joint 5's value
(PAPER_TAU_A_BOUND, PAPER_PHI_BOUND).  (27) prints "diag(phi_n)^T G_1^T" with a minus inside the
matrix and a minus in front; the product is +Phi G_1^T mu_1, as derived above.

Safety: non-finite / lower > upper bounds, a ProxSuite status other than SOLVED, or a non-finite
solution fall back to the NRIC law (qdd* = qdd_free, lambda = 0, gtmu = 0) for that tick, counted in
``fallback_count``; the command is clamped to the actuator limits (counted in ``clamp_count``).

Implementation (per-tick cost at 2 kHz): step() evaluates exactly the formulas above, operation by
operation in the same order, with intermediate results in preallocated buffers (ufuncs with ``out``),
so its results are the ones of the plain numpy expressions bit for bit. The arrays it returns are fresh
every tick (a CnricOutput stays valid after the next step). H, g, l, u live in one flat buffer (one
finiteness check); C = I is passed to ProxSuite once, at init(), and kept by update(). With a
PinocchioModel the controller calls pin.crba / pin.nonLinearEffects on the model's own pin.Model /
pin.Data (checked at construction to give the model's mass_matrix / nonlinear_effects bit for bit).
"""
import math
import time
from dataclasses import dataclass

import numpy as np
from proxsuite import proxqp

from dob_control_ros.controllers.gains import per_joint

_SOLVED = proxqp.QPSolverOutput.PROXQP_SOLVED
# ufuncs used per tick (module names: fewer lookups)
_add, _sub, _mul, _div, _neg = np.add, np.subtract, np.multiply, np.divide, np.negative
_max, _min, _isfinite, _less_equal = np.maximum, np.minimum, np.isfinite, np.less_equal
_all, _equal = np.logical_and.reduce, np.equal

MODES = ('nric', 'enr_bounds', 'torque_limit')

# Paper's gains (Sec. V, Indy7, 2 kHz).
PAPER_K_TAU_A = 132.0                                   # (L + I/gamma^2) = 132 I
PAPER_LP = (14.0, 14.0, 8.0, 8.0, 8.0, 8.0)
PAPER_KV = (7.0, 7.0, 5.0, 5.0, 4.0, 4.0)
PAPER_KP = (20.0, 20.0, 14.0, 14.0, 11.0, 11.0)
PAPER_ENR_BOUND = 0.005                                 # rad, Experiment 1
# Experiment 2 prints 5 values for 6 joints; joint 6 repeats joint 5 (see module doc).
PAPER_TAU_A_BOUND = (18.0, 18.0, 8.0, 8.0, 2.0, 2.0)    # N m
PAPER_PHI_BOUND = tuple(0.2 * x for x in (1.0, 1.0, 1.0, 1.0, 2.0, 2.0))  # rad/s^2
PAPER_DT = 1.0 / 2000.0


@dataclass
class CnricOutput:
    tau: np.ndarray        # command after the actuator clamp
    tau_c: np.ndarray      # (9) or (23)
    tau_a: np.ndarray      # (2)
    e_nr: np.ndarray       # q_n - q_r at this tick
    gtmu: np.ndarray       # G^T mu* on the qdd block (generalized constraint force on the nominal robot)
    lam: np.ndarray        # lambda* (zeros unless torque_limit)
    qdd: np.ndarray        # qdd* integrated by the nominal robot
    phi_n: np.ndarray
    status: str            # 'none' (nric), 'solved', or the failure reason
    solve_time: float      # s, perf_counter around qp.solve() (0 in nric mode)
    fallback: bool
    clamped: bool


def _gain(value, n, name, allow_zero=False):
    return per_joint(value, n, f'C-NRIC: {name}', allow_zero=allow_zero)


def _bounds(lower, upper, n, name, must_contain_zero=True):
    up = np.asarray(upper, dtype=float)
    up = np.full(n, float(up)) if up.ndim == 0 else up
    lo = -up if lower is None else np.asarray(lower, dtype=float)
    lo = np.full(n, float(lo)) if lo.ndim == 0 else lo
    for nm, v in (('lower', lo), ('upper', up)):
        if v.shape != (n,):
            raise ValueError(f'C-NRIC: {name} {nm} bound has {v.size} values, the model has {n} joints')
        if not np.all(np.isfinite(v)):
            # An infinite bound would make every QP non-finite and the controller silently run NRIC.
            raise ValueError(f'C-NRIC: {name} {nm} bound must be finite (use a large value for "none"): {v}')
    if np.any(lo > up):
        raise ValueError(f'C-NRIC: {name} bounds have lower > upper: lower {lo}, upper {up}')
    if must_contain_zero and (np.any(lo > 0.0) or np.any(up < 0.0)):
        raise ValueError(f'C-NRIC: {name} bounds must contain 0 (lower <= 0 <= upper): {lo}, {up}')
    return lo.copy(), up.copy()


class ConstrainedNric:
    """C-NRIC for any n-DOF EulerLagrangeModel (the nominal model). One ``step`` per period ``dt``.

    Parameters: ``k_tau_a`` = (L + I/gamma^2) diagonal, or give ``L`` and ``gamma`` instead
    (k_tau_a = L + 1/gamma^2); ``lp``, ``kv``, ``kp`` diagonals; ``enr_bound`` (upper, lower =
    -upper unless ``enr_lower``), ``tau_a_bound``/``tau_a_lower``, ``phi_bound``/``phi_lower``;
    ``c`` the lambda cost; ``torque_limit`` the actuator clamp (inf = none).
    """

    def __init__(self, model, dt=PAPER_DT, mode='nric', k_tau_a=PAPER_K_TAU_A, lp=PAPER_LP,
                 kv=PAPER_KV, kp=PAPER_KP, L=None, gamma=None, enr_bound=PAPER_ENR_BOUND,
                 enr_lower=None, tau_a_bound=PAPER_TAU_A_BOUND, tau_a_lower=None,
                 phi_bound=PAPER_PHI_BOUND, phi_lower=None, c=1e-3, torque_limit=math.inf,
                 q0=None, qd0=None, eps_abs=1e-9, max_iter=1000):
        if mode not in MODES:
            raise ValueError(f'C-NRIC: mode must be one of {MODES}, got {mode!r}')
        n = int(model.dof)
        if n <= 0:
            raise ValueError(f'C-NRIC: model has {n} joints')
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'C-NRIC: dt must be finite and > 0, got {dt}')
        self.model, self.n, self.dt, self.mode = model, n, float(dt), mode
        if gamma is not None or L is not None:
            if gamma is None or L is None:
                raise ValueError('C-NRIC: give both L and gamma, or k_tau_a = L + 1/gamma^2')
            if not (math.isfinite(gamma) and gamma > 0.0):
                raise ValueError(f'C-NRIC: gamma must be > 0, got {gamma}')
            k_tau_a = _gain(L, n, 'L', allow_zero=True) + 1.0 / gamma ** 2
        self.K = _gain(k_tau_a, n, '(L + I/gamma^2)')
        self.lp = _gain(lp, n, 'L_p')
        self.kv = _gain(kv, n, 'k_v')
        self.kp = _gain(kp, n, 'k_p')
        if not (math.isfinite(c) and c > 0.0):
            raise ValueError(f'C-NRIC: lambda cost c must be finite and > 0, got {c}')
        self.c = float(c)
        self.enr_lower, self.enr_upper = _bounds(enr_lower, enr_bound, n, 'e_nr')
        self.tau_a_lower, self.tau_a_upper = _bounds(tau_a_lower, tau_a_bound, n, 'tau_a')
        self.phi_lower, self.phi_upper = _bounds(phi_lower, phi_bound, n, 'phi_n')
        lim = np.asarray(torque_limit, dtype=float)
        lim = np.full(n, float(lim)) if lim.ndim == 0 else lim
        if lim.shape != (n,) or np.any(np.isnan(lim)) or np.any(lim <= 0.0):
            raise ValueError(f'C-NRIC: torque_limit must be > 0 per joint (inf = none), got {torque_limit}')
        self.torque_limit = lim.copy()

        self.q_n = np.zeros(n) if q0 is None else np.array(q0, dtype=float)
        self.qd_n = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float)
        self.last_qdd = np.zeros(n)              # the acceleration of the last step (advance_nominal)
        if self.q_n.shape != (n,) or self.qd_n.shape != (n,):
            raise ValueError(f'C-NRIC: q0/qd0 must have {n} values')
        self.fallback_count = 0
        self.clamp_count = 0
        self.solve_count = 0
        self._pin = _pinocchio_direct(model, self.q_n, self.qd_n)

        # a_i of the tau_a prediction (constant).
        self._a = self.K * self.dt * (1.0 + self.lp * self.dt)
        nx = 2 * n if mode == 'torque_limit' else n
        self.nx = nx
        # H, g, l, u are views of one flat buffer, so one reduction checks them all for finiteness.
        self._qpbuf = np.zeros(nx * nx + 3 * nx)
        self._H = self._qpbuf[:nx * nx].reshape(nx, nx)
        self._g, self._l, self._u = (self._qpbuf[nx * nx + i * nx:nx * nx + (i + 1) * nx] for i in range(3))
        self._C = np.eye(nx)
        # M_n: enr_bounds writes it straight into H (H = M_n); otherwise its own buffer.
        self._M = self._H if mode == 'enr_bounds' else np.zeros((n, n))
        i, j = np.indices((n, n))
        self._sym = (np.minimum(i, j) * n + np.maximum(i, j)).ravel()   # M[i, j] <- M[min(i,j), max(i,j)]
        self._M_flat = self._M.reshape(-1)
        # Scalars as 0-d arrays: a ufunc takes them faster than Python floats (same values).
        self._dt_, self._dt2_ = np.array(self.dt), np.array(self.dt * self.dt)
        self._0_, self._1_ = np.array(0.0), np.array(1.0)
        # Scratch (never returned).
        self._tmp = np.zeros(n)
        self._tmp2 = np.zeros(n)
        self._ed = np.zeros(n)
        self._p = np.zeros(n)
        self._nlim = np.zeros(n)
        # Boolean scratch: [isfinite(H, g, l, u), l <= u] and [isfinite(x), isfinite(z)], one reduction each.
        self._ok_qp = np.zeros(self._qpbuf.size + nx, dtype=bool)
        self._ok_fin, self._ok_lu = self._ok_qp[:self._qpbuf.size], self._ok_qp[self._qpbuf.size:]
        self._ok_xz = np.zeros(2 * nx, dtype=bool)
        self._ok_x, self._ok_z = self._ok_xz[:nx], self._ok_xz[nx:]
        self._ok_n = np.zeros(n, dtype=bool)                  # phi finite; tau == raw
        self._r_hi, self._r_lo = np.zeros(n), np.zeros(n)   # lambda box scratch
        self._phi_key, self._phi_ok = None, False
        if mode == 'torque_limit':
            H = self._H
            self._H11, self._H12, self._H21, self._H22 = H[:n, :n], H[:n, n:], H[n:, :n], H[n:, n:]
            self._H_top, self._H_bottom = H[:n], H[n:]
            self._cI, self._cI_c = self.c * np.eye(n), self.c        # c I (rebuilt if c is changed)
            self._g1, self._g2 = self._g[:n], self._g[n:]
            self._l1, self._l2 = self._l[:n], self._l[n:]
            self._u1, self._u2 = self._u[:n], self._u[n:]
        self.qp = None
        if mode != 'nric':
            self.qp = proxqp.dense.QP(nx, 0, nx)
            s = self.qp.settings
            s.eps_abs = eps_abs
            s.eps_rel = 0.0
            s.max_iter = max_iter
            s.verbose = False
            s.compute_timings = False
            # Fixed dimensions: init once with a placeholder problem, then update() every tick.
            # C = I is given here only: update() without C keeps the model's C (update_preconditioner
            # defaults to False, so the Ruiz scaling computed here is kept, as before).
            np.fill_diagonal(self._H, 1.0)
            self._l.fill(-1.0)
            self._u.fill(1.0)
            self.qp.init(self._H, self._g, None, None, self._C, self._l, self._u)
            s.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT

    # ------------------------------------------------------------------------------------------
    def reset(self, q0, qd0=None):
        self.q_n[:] = q0
        self.qd_n[:] = 0.0 if qd0 is None else qd0
        self.last_qdd.fill(0.0)

    def advance_nominal(self, h):
        """Move the nominal robot by h seconds (h < 0: back) with the last integrated acceleration held (the
        same semi-implicit Euler): when a state sample came later (or earlier) than the period the last step
        advanced it by, so that q_n refers to the new sample's time before the law runs (else e_nr would be
        off by ~ h q_n')."""
        if not math.isfinite(h):
            raise ValueError(f'C-NRIC: advance_nominal needs a finite h, got {h}')
        if h == 0.0:
            return
        self.qd_n += h * self.last_qdd
        self.q_n += h * self.qd_n

    def qp_matrices(self):
        """Copies of the last QP (H, g, C, l, u), for checks (e.g. a cold solve)."""
        return self._H.copy(), self._g.copy(), self._C.copy(), self._l.copy(), self._u.copy()

    def step(self, q_r, qd_r, q_d, qd_d, qdd_d, dt=None):
        """One control period. ``dt`` (default: the constructor's) is the period AHEAD: the nominal robot
        is advanced over it after the law, and the one-step prediction (19) uses it. A caller that missed
        a state sample first brings the nominal robot to the new sample's time with ``advance_nominal``
        (the gap minus the period it already advanced), then steps with the normal period.

        Every array in the returned CnricOutput is freshly allocated (none is a buffer of the
        controller), so outputs kept by the caller stay valid after the next step."""
        # Per-tick cost is dominated by the number of numpy calls on n-vectors: ufuncs are called
        # with a preallocated ``out`` (positional) where the result is not returned, and each one is
        # an operation of the plain formula on the same operands (bit-identical results; see
        # test_cnric.py, which keeps the plain version as the reference).
        if dt is None or dt == self.dt:
            dt, a_tau, dt_, dt2_ = self.dt, self._a, self._dt_, self._dt2_
        else:
            if not (math.isfinite(dt) and dt > 0.0):
                raise ValueError(f'C-NRIC: step dt must be finite and > 0, got {dt}')
            a_tau = self.K * dt * (1.0 + self.lp * dt)
            dt_, dt2_ = np.array(dt), np.array(dt * dt)
        sub, mul, add, neg = _sub, _mul, _add, _neg
        n, mode = self.n, self.mode
        q_n, qd_n = self.q_n, self.qd_n
        t1, t2 = self._tmp, self._tmp2
        m = self._M
        pin = self._pin
        if pin is not None:
            # PinocchioModel.mass_matrix / nonlinear_effects with fewer temporaries: crba's upper
            # triangle gathered into both halves; "+ 0.0" turns -0.0 into 0.0 exactly like
            # np.triu(m) + np.triu(m, 1).T does (bit-identical M).
            mdl = self.model
            add(pin.crba(mdl.model, mdl.data, q_n).take(self._sym), self._0_, self._M_flat)
            nle = pin.nonLinearEffects(mdl.model, mdl.data, q_n, qd_n)     # C_n qd_n + g_n
        else:
            np.copyto(m, self.model.mass_matrix(q_n))
            nle = self.model.nonlinear_effects(q_n, qd_n)                   # C_n qd_n + g_n
        # phi = -(k_v e_nd' + k_p e_nd)                                                  (9)
        phi = sub(qd_n, qd_d)
        mul(phi, self.kv, phi)
        mul(sub(q_n, q_d, t1), self.kp, t1)
        neg(add(phi, t1, phi), phi)
        qdd_free = add(qdd_d, phi)                               # (16) = M^-1 (tau_c - C qd - g)
        e_nr = sub(q_n, q_r)
        ed_nr = sub(qd_n, qd_r, self._ed)
        tau_a = mul(self.lp, e_nr)
        mul(add(tau_a, ed_nr, tau_a), self.K, tau_a)            # (2) K (e_nr' + L_p e_nr)
        # One-step prediction terms (19)-(20): e_nr[k+1] = p + dt^2 qdd.
        p = add(mul(ed_nr, dt_, self._p), e_nr, self._p)

        lam = gtmu = None
        status, solve_time, fallback = 'none', 0.0, False
        qdd = qdd_free
        if mode != 'nric':
            H, g, l, u = self._H, self._g, self._l, self._u
            if mode == 'enr_bounds':
                # H = M_n (m is H's buffer), g = -M_n qdd_free, box (21)-(22)
                neg(m.dot(qdd_free, g), g)
                _div(sub(self.enr_lower, p, l), dt2_, l)
                _div(sub(self.enr_upper, p, u), dt2_, u)
            else:
                # H = [[M, M Phi], [Phi M, Phi M Phi + c I]] written block by block into H.
                h12, h22 = self._H12, self._H22
                np.copyto(self._H11, m)
                mul(m, phi, h12)                                 # M Phi (columns scaled)
                if pin is not None:
                    # [Phi M, Phi M Phi] = Phi [M, M Phi] in one go: M is symmetric bit for bit, so
                    # (Phi M)_ij = phi_i m_ij = (M Phi)^T_ij.
                    mul(phi[:, None], self._H_top, self._H_bottom)
                else:
                    np.copyto(self._H21, h12.T)
                    mul(phi[:, None], h12, h22)
                if self.c != self._cI_c:
                    self._cI, self._cI_c = self.c * np.eye(n), self.c
                add(h22, self._cI, h22)                          # + c I (all of it: -0.0 + 0.0 = 0.0)
                g1 = neg(m.dot(qdd_free, t1), self._g1)          # -M qdd_free (t1 = M qdd_free)
                mul(phi, g1, self._g2)                           # -Phi M qdd_free
                b = mul(self.lp, p, t2)
                mul(add(b, ed_nr, b), self.K, b)                 # predicted tau_a[k+1] = b + a qdd
                _div(sub(self.tau_a_lower, b, self._l1), a_tau, self._l1)
                _div(sub(self.tau_a_upper, b, self._u1), a_tau, self._u1)
                self._lambda_box(phi, self._l2, self._u2)
            # H, g, l, u all finite and l <= u: one reduction (which one failed only when one did).
            _isfinite(self._qpbuf, self._ok_fin)
            _less_equal(l, u, self._ok_lu)
            if not _all(self._ok_qp):
                if not _all(self._ok_fin):
                    status, fallback = 'non_finite_problem', True
                else:
                    status, fallback = 'infeasible_bounds', True
            else:
                self.qp.update(H=H, g=g, l=l, u=u)               # C = I stays from init()
                t0 = time.perf_counter()
                self.qp.solve()
                solve_time = time.perf_counter() - t0
                self.solve_count += 1
                res = self.qp.results
                st = res.info.status
                if st != _SOLVED:
                    status, fallback = str(st).split('.')[-1], True
                else:
                    x, z = res.x, res.z
                    _isfinite(x, self._ok_x)
                    _isfinite(z, self._ok_z)
                    if not _all(self._ok_xz):
                        status, fallback = 'non_finite_solution', True
                    else:
                        status = 'solved'
                        if mode == 'torque_limit':
                            xc = x.copy()
                            qdd, lam = xc[:n], xc[n:]            # views of a fresh copy
                        else:
                            qdd = x.copy()
                        gtmu = z[:n].copy()
            if fallback:
                self.fallback_count += 1
                qdd = qdd_free
                lam = gtmu = None

        # tau_c = M_n (qdd_d + (1 - lambda*) phi_n) + C_n qd_n + g_n                   (9) / (23)
        if lam is not None:
            w = mul(sub(self._1_, lam, t2), phi, t2)
            tau_c = add(m.dot(add(w, qdd_d, w), t1), nle)
        elif mode == 'enr_bounds':
            tau_c = sub(nle, self._g)                            # g = -M qdd_free (lambda = 0)
        elif mode == 'nric':
            tau_c = add(m.dot(qdd_free, t1), nle)
        else:
            tau_c = add(t1, nle)                                 # torque_limit: t1 = M qdd_free already
        raw = add(tau_c, tau_a, t2)                              # (10)
        # np.clip(raw, -limit, limit) = min(max(raw, -limit), limit); limit is read every tick.
        lim = self.torque_limit
        tau = _max(raw, neg(lim, self._nlim))
        _min(tau, lim, out=tau)
        clamped = not _all(_equal(tau, raw, self._ok_n))      # any(tau != raw) (NaN != NaN)
        if clamped:
            self.clamp_count += 1
        # Nominal robot (17)/(27), semi-implicit Euler = prediction (19).
        add(qd_n, mul(qdd, dt_, t1), qd_n)
        add(q_n, mul(qd_n, dt_, t1), q_n)
        np.copyto(self.last_qdd, qdd)                            # for advance_nominal
        if lam is None:
            lam = np.zeros(n)
        if gtmu is None:
            gtmu = np.zeros(n)
        # positional, in field order (cheaper than keywords)
        return CnricOutput(tau, tau_c, tau_a, e_nr, gtmu, lam, qdd, phi, status, solve_time, fallback,
                           clamped)

    def _lambda_box(self, phi, lo, hi):
        """Box on lambda from (26) and lambda in [0, 1] (module doc), written into lo, hi.

        Per joint: phi_i > 0: [max(0, 1 - phi_hi/phi_i), min(1, 1 - phi_lo/phi_i)]; phi_i < 0: the two
        ratios swap; phi_i = 0 (or NaN): [0, 1]."""
        if (np.count_nonzero(phi) == self.n and _all(_isfinite(phi, self._ok_n))
                and self._phi_bounds_contain_zero()):
            # Every phi_i finite and != 0, phi_lo <= 0 <= phi_hi: the ratio the lower end uses
            # (phi_hi/phi_i if phi_i > 0, phi_lo/phi_i if phi_i < 0) is the larger one, >= 0; the
            # other one is <= 0, so the upper end is min(1, 1 - (<= 0)) = 1. Same values as the
            # masked form below (bit for bit), fewer operations.
            r_hi, r_lo = self._r_hi, self._r_lo
            _max(_div(self.phi_upper, phi, r_hi), _div(self.phi_lower, phi, r_lo), out=r_hi)
            _max(_sub(self._1_, r_hi, r_hi), self._0_, out=lo)
            hi.fill(1.0)
            return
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

    def _phi_bounds_contain_zero(self):
        """phi_lower <= 0 <= phi_upper (the constructor checks it; the arrays are public and read every
        tick, so it is re-checked whenever their contents change)."""
        up, lo = self.phi_upper, self.phi_lower
        if not (type(up) is np.ndarray and type(lo) is np.ndarray):
            return False
        key = up.tobytes() + lo.tobytes()
        if key != self._phi_key:
            self._phi_key = key
            self._phi_ok = bool(up.dtype == lo.dtype == np.float64 and up.shape == lo.shape == (self.n,)
                                and np.all(lo <= 0.0) and np.all(up >= 0.0))
        return self._phi_ok


def _pinocchio_direct(model, q, qd):
    """The pinocchio module if ``model`` is a PinocchioModel (or a subclass keeping its mass_matrix and
    nonlinear_effects) over a pin.Model/pin.Data pair: step() then calls pin.crba and
    pin.nonLinearEffects on ``model.model``, ``model.data`` (read every tick) instead of the model's
    methods, which compute the same values with extra temporaries. Checked here, at (q, qd + 0.5), to
    give the methods' values bit for bit. Else None (step() calls the methods)."""
    if not (hasattr(model, 'model') and hasattr(model, 'data')):
        return None
    try:
        import pinocchio as pin
        from dob_control_ros.models.pinocchio_model import PinocchioModel
    except ImportError:
        return None
    cls = type(model)
    if not (isinstance(model.model, pin.Model) and isinstance(model.data, pin.Data)
            and getattr(cls, 'mass_matrix', None) is PinocchioModel.mass_matrix
            and getattr(cls, 'nonlinear_effects', None) is PinocchioModel.nonlinear_effects):
        return None
    n = model.dof
    i, j = np.indices((n, n))
    qd = qd + 0.5
    try:
        m = np.add(pin.crba(model.model, model.data, q).take(np.minimum(i, j) * n + np.maximum(i, j)), 0.0)
        nle = pin.nonLinearEffects(model.model, model.data, q, qd).copy()
        same = (m.tobytes() == np.asarray(model.mass_matrix(q), dtype=float).tobytes()
                and nle.tobytes() == np.asarray(model.nonlinear_effects(q, qd), dtype=float).tobytes())
    except Exception:                                   # noqa: BLE001 - any mismatch: use the methods
        return None
    return pin if same else None
