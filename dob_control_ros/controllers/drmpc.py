"""Disturbance-rejection MPC (DRMPC) of the wheeled mobile robot, seed 000. Pure CasADi/numpy.

Model (seed 000, "Tracking" and "Discretization"; derived in models/unicycle.py): error state
(p_rf, theta_rf) in the follower frame, forward-Euler steps of length delta,

    p[k+1]        = p[k] + delta ([[0, w_k], [-w_k, 0]] p[k] + u_rf[k])
    theta_rf[k+1] = theta_rf[k] + delta (w_r - w_k)
    u_rf[k]       = [v_r cos theta_rf[k] - v_k,  v_r sin theta_rf[k] - rho w_k]

with the leader input u_r = (v_r, w_r) held over the horizon and the MPC input u~_f[k] = (v_k, w_k)
free of the disturbance (the compound execution removes it).

    min  sum_{k=0}^{N-1} p[k]' P p[k] + u_rf[k]' Q u_rf[k]  +  terminal_weight ||p[N]||^2
    s.t. u~_f[k] - [d_hat, 0] in U = {|u|/a + |w|/b <= 1}           (k = 0..N-1)
         ||p[k]||^2 <= (r N / k)^2                                 (k = 1..N-1)
         ||p[N]||^2 <= epsilon^2                        (implies the k = N row, as eps <= r)

The diamond is written as two two-sided linear rows per k, -1 <= (v_k - d_hat)/a +- w_k/b <= 1,
i.e. exactly the four linear inequalities +-(v_k - d_hat)/a +- w_k/b <= 1 (no fabs: see DESIGN.md).
The feasibility rows are smooth squared norms. The executed command is the compound input
u_f = u~_f*(0) - [d_hat, 0] (seed 000, "Compound Execution").

Extension 1 of the seed (short horizons): the feasibility rows start switched off (upper bound
+inf, same prebuilt solver, no rebuild); after every successful solve the predicted trajectory
is checked against them and, the first time it satisfies them, they are switched on and stay on
until reset().

Solver. Multiple shooting, variables stage-ordered [x0, u0, x1, u1, ..., xN] (5N + 3), SX with
expand, exact Hessian. Default ``solver='sqp_qrqp+ipopt'``:
  * warm ticks: CasADi ``sqpmethod`` + ``qrqp`` (sparse active-set QP), started from the shifted
    previous primal solution and the multipliers of its active rows (1 SQP iteration typical);
  * if that fails (or hits its share of the time budget), IPOPT from the same primal-dual point;
  * cold ticks (first call, after reset() or a stop): IPOPT from a rollout of the saturated local
    feedback law (see _cold_guess), IPOPT options tuned separately for cold and warm starts.
Every solver is stopped at the deadline by an nlpsol iteration_callback (IPOPT's max_wall_time is
only a backstop), and the qrqp iteration limit bounds the length of one SQP iteration.
``solver='rti_hpipm+ipopt'``: the real-time iteration instead of the warm SQP (one Gauss-Newton QP per tick,
HPIPM's Riccati interior point; see _RealTimeIteration), IPOPT as above for cold starts and failed QPs.
Measured with ``benchmarks/bench_drmpc.py --baseline-ticks 0 --solver S --horizon N`` (closed loop,
400 ticks, this 2-core machine; solve-time median / p99 / max in ms):
    S                 N = 80                 N = 8
    sqp_qrqp+ipopt    0.80 / 1.6 / 8.2       0.24 / 0.45 / 2.5   no fallbacks (default)
    ipopt             3.2 / 7.2 / 8.5        1.3 / 3.0 / 113     (1 shifted_plan at N = 8)
    sqp_qrqp alone    0.80 / 1.6 / 9.0       0.26 / 0.45 / 2.1   fails from cold in hard states
    sqp_osqp          1.4 / 57 / 122         0.33 / 0.68 / 2.3   osqp rejects non-convex QPs
    fatrop            43 / 150 / 300         0.41 / 42 / 258     stalls (Riccati regularisation
                                                                 of the indefinite Hessian)
The real-time iteration against the default in the same process, on a day this machine was slower than for the
table above (``--solver rti_hpipm+ipopt --reference sqp_qrqp+ipopt``; median / p99 / max in ms):
    S                 N = 80                 N = 8
    rti_hpipm+ipopt   1.10 / 2.1 / 12.4      0.53 / 1.0 / 4.4    no fallbacks; 0.78x / 0.90x the SQP's median
    sqp_qrqp+ipopt    1.41 / 2.6 / 11.9      0.59 / 1.0 / 4.2
Its tracking is the SQP's (RMS 3.423e-4 m both at N = 80; its summed stage cost 0.1 % higher, the one-iteration lag
in the transient). Its floor is HPIPM's through CasADi here: ~0.24 ms per call plus ~0.1 ms per interior-point
iteration at N = 80 (5-7 iterations), so a median <= 0.3 ms is out of its reach.
Single shooting (2N variables, dense Hessian; experiment outside this module): IPOPT 8.7 ms median
at N = 80 (vs 3.2 multiple shooting), qrqp/qpoases unreliable at N = 80 (qpoases max 5 s).
Convexified SQP ('regularize' / 'eigen-clip') lost quadratic convergence (30+ iterations).
sqp_qrqp alone is as fast as the pair in steady state, but from a cold start it fails (stalls in
'Search_Direction_Becomes_Too_Small' or hits limits, relaxed retry included) on 32/200 (N = 80) and
26/200 (N = 8) random states (|p_rf| up to 4 m, any heading, |d_hat| <= 0.8) where IPOPT and the
pair solve all 200: hence the pair. Interior-point multipliers are cleaned (inactive
rows set to 0) before warm-starting qrqp, whose initial active set is read from their signs.

Fallbacks (each counted in MpcResult.fallback and in ``DisturbanceRejectionMPC.counters``).
A primary solve "fails" when the solver reports failure (infeasible, iteration limit, stopped at
the deadline, exception), its wall time exceeds the time budget (time_budget_fraction * delta), or
the solution is not finite or violates a constraint by more than ``check_tol``. Then, in order:
  1. 'shifted_plan': the last computed plan shifted by one step per tick since it was computed,
     if it is at most ``max_shifted_steps`` ticks old and every remaining step still satisfies the
     input constraint with the current d_hat;
  2. 'relaxed': the same problem without the feasibility rows, cold-started (the seed's fmincon
     retry), with a fresh time budget; the activation flag is kept (rows on again next tick); after a
     'stop' it is not cold-started again but resumed from the previous relaxed iterate by the fast SQP
     (warm, with its multipliers), so that a machine too slow for a cold solve within the budget still
     gets out of 'stop' (test_drmpc_edges.py: a slow-clock closed loop; before, it stayed stopped);
  3. 'local_law' (final_fallback 'local_law', the default): the first input of the saturated local
     feedback law (k1, k2) that the cold guess rolls out (_cold_guess: d/dt ||p_rf||^2 = -2 p_rf' K p_rf
     where it is not saturated), inside the diamond. The robot keeps following while no solve fits, and
     the next primary solve starts from that law's rollout (the relaxed one still resumes its iterate).
     With 'stop' as the last resort a loaded machine latched: the stopped robot fell behind, the harder
     problem fit even less, and it stayed stopped (CI-like runs of wmr_dob1_noise_n80: every tick 'stop',
     3.9-4.3 m of error; test_drmpc_edges.py reproduces it with a slow clock);
  3'. 'stop' (final_fallback 'stop'): zero velocity command (u~_f(0) = [d_hat, 0]); the last finite
     iterate is kept as the next warm start, so a hard problem can converge over a few ticks while
     stopped.
Worst-case wall time of one solve() is therefore about 2 x time_budget (0.8 delta by default).
Finally the command is checked against the diamond; if solver tolerance puts it outside
(|v|/a + |w|/b > 1) it is scaled onto the boundary and ``projected`` is set (the NLP already uses
1 - DIAMOND_MARGIN, so this is a last guard that should not trigger).
"""
import math
import time
from dataclasses import dataclass, field

import numpy as np
import casadi as ca

# The NLP's diamond is |.|/a + |.|/b <= 1 - DIAMOND_MARGIN, so that solver tolerances (IPOPT
# relaxes bounds by ~1e-8) do not put the executed command outside the true set; the final
# projection in solve() stays as the last guard.
DIAMOND_MARGIN = 1e-7
FALLBACKS = ('none', 'shifted_plan', 'relaxed', 'local_law', 'stop')
FINAL_FALLBACKS = ('local_law', 'stop')
SOLVERS = ('sqp_qrqp+ipopt', 'rti_hpipm+ipopt', 'ipopt', 'sqp_qrqp', 'sqp_osqp', 'fatrop')


def _merge(base, extra):
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def diamond_rows(v, w, d_hat, a, b):
    """The two linear rows of the input set used in the NLP (numpy or CasADi arguments).

    (v - d_hat, w) is in U = {|u|/a + |w|/b <= 1} iff both rows lie in [-1, 1], i.e. iff the four
    linear inequalities +-(v - d_hat)/a +- w/b <= 1 hold.
    """
    vt = (v - d_hat) / a
    wt = w / b
    return vt + wt, vt - wt


def in_diamond(v, w, a, b, tol=0.0):
    """|v|/a + |w|/b <= 1 + tol (the seed's definition of U, with fabs)."""
    return abs(v) / a + abs(w) / b <= 1.0 + tol


def feasibility_radius(a, varrho, v_r_max, k1=1.0, k2=1.0):
    """Seed 000: r = (a - varrho)(1 - lambda_r) / sqrt(k1^2 + k2^2), lambda_r = sqrt(2)/a max|v_r|.

    varrho bounds the disturbance-estimation error |d_v - d_hat| (the DOB's job), v_r_max the
    leader speed, k1, k2 the gains of the local feedback law used in the seed's feasibility proof.
    Needs 0 <= varrho < a and lambda_r < 1 (else no r > 0 exists).
    """
    a, varrho, v_r_max = float(a), float(varrho), abs(float(v_r_max))
    if not a > 0.0:
        raise ValueError(f'a must be > 0, got {a}')
    if not 0.0 <= varrho < a:
        raise ValueError(f'varrho must be in [0, a) = [0, {a:g}), got {varrho}')
    lam = math.sqrt(2.0) / a * v_r_max
    if not lam < 1.0:
        raise ValueError(f'v_r_max must be < a/sqrt(2) = {a / math.sqrt(2.0):g} '
                         f'(lambda_r = {lam:g} >= 1), got {v_r_max}')
    kn = math.hypot(float(k1), float(k2))
    if not kn > 0.0:
        raise ValueError('k1, k2: at least one must be non-zero')
    return (a - varrho) * (1.0 - lam) / kn


class _Deadline(ca.Callback):
    """nlpsol iteration callback that stops the solver once perf_counter() passes ``deadline``."""

    def __init__(self):
        ca.Callback.__init__(self)
        self.deadline = float('inf')
        self.construct('drmpc_deadline', {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return 'ret'

    def get_sparsity_in(self, i):
        # Only the return value matters; declare empty inputs so nothing is copied.
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        return [1 if time.perf_counter() > self.deadline else 0]


# HPIPM for the real-time iteration's QP: mode 'speed' with all residuals 1e-8. Iterated, the real-time iteration
# then stops at the NLP's optimum (plan within 1.5e-8 of IPOPT's at tol 1e-10, test_drmpc_rti.py); with 'speed_abs'
# and 1e-6 it stopped 4.4e-4 away (cost 3.4e-6 higher), for 6 % less time per tick (bench_drmpc.py's closed loop:
# median 1.06 against 1.13 ms).
# A real-time iteration's answer whose shooting gaps (its model's one-step error, m and rad) exceed this is refused
# and retried by the robust solver: its prediction is then not the model's. Measured in bench_drmpc.py's closed loops:
# at most 8.7e-4 (N = 80) and 1.6e-3 (N = 8), in the start-up transient; median 1e-11.
RTI_MAX_GAP = 1e-2
# An absent bound (the feasibility rows while off, their lower side) reaches HPIPM as this number: CasADi's default
# 1e8 carries a rounding of 1e8 eps = 1.5e-8 into the residuals, above the 1e-8 asked (HPIPM then ran to its
# iteration limit). The rows' values in dz are below 1e3 (2 p' dp at 10 m away: 200).
HPIPM_INF = 1e5
HPIPM_OPTIONS = {'mode': 'speed', 'iter_max': 30, 'res_g_max': 1e-8, 'res_b_max': 1e-8, 'res_d_max': 1e-8,
                 'res_m_max': 1e-8}


def _psd_sqrt(M):
    """The symmetric square root of a positive semidefinite matrix (M = S S, S = S')."""
    M = np.asarray(M, dtype=float)
    ev, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * np.sqrt(np.maximum(ev, 0.0))) @ V.T


class _RealTimeIteration:
    """One Gauss-Newton SQP iteration per tick (the real-time iteration, Diehl, Bock and Schloeder, SIAM J. Control
    Optim. 43(5), 2005), its QP solved by HPIPM's Riccati-based interior point (CasADi's 'hpipm' conic), which
    works on the stage structure: per tick O(N) instead of the O(N^3) of a dense QP.

    At the shifted previous plan z (x_0 set to the measured state) the QP in dz is

        min 1/2 dz' (2 R_z' R_z) dz + (2 R_z' R)' dz    s.t.  lbg - g(z) <= g_z dz <= ubg - g(z)

    with the cost's Gauss-Newton Hessian (J = ||R||^2, positive semidefinite, so no convexification and no line
    search) and the constraints linearised, and z + dz is the answer. Its linear rows (the initial state and the
    diamond) hold to the QP's tolerance; the shooting gaps and the feasibility rows' norms to first order, and the
    next tick's iteration closes what remains. The largest gap is in the status; above RTI_MAX_GAP the answer is
    refused (after a jump of the state the linearisation is far off). Called like an nlpsol (x0, p, lbg, ubg; x,
    lam_g, lam_x, f; stats()) so that the pair's fallback chain treats it as the fast solver.

    HPIPM's layout: variables [x0 u0 x1 u1 .. xN] (the NLP's already) and rows [gap0 lincon0 gap1 lincon1 ..],
    the gap rows as x_{k+1} = A x_k + B u_k (A B -I): the NLP's gap rows x_{k+1} - f are negated here.
    """

    def __init__(self, mpc, z, par, R, g, kinds):
        N, nz = mpc.N, z.shape[0]
        sign = np.where(np.array(kinds) == 'gap', -1.0, 1.0)
        gq = g * ca.DM(sign)
        Rz = ca.jacobian(R, z)
        H = 2.0 * ca.mtimes(Rz.T, Rz)
        A = ca.jacobian(gq, z)
        self._lin = ca.Function('drmpc_rti_linearise', [z, par], [H, 2.0 * ca.mtimes(Rz.T, R), A, gq])
        self.residuals = ca.Function('drmpc_rti_residuals', [z, par], [R])     # J = ||R||^2 (tests check it)
        self._eval = mpc._eval
        ng = [5] + [3] * (N - 1) + [1]        # stage 0: init (3) + diamond (2); k: diamond + norm row; N: norm row
        assert sum(ng) + 3 * N == g.shape[0], 'row layout changed: update the RTI stage sizes'
        self._qp = ca.conic('drmpc_rti_qp', 'hpipm', {'h': H.sparsity(), 'a': A.sparsity()},
                            {'N': N, 'nx': [3] * (N + 1), 'nu': [2] * N + [0], 'ng': ng, 'error_on_fail': False,
                             'print_time': False, 'inf': HPIPM_INF, 'hpipm': dict(HPIPM_OPTIONS)})
        self._sign = sign
        self._nz = nz
        self.checked_rows = np.isin(kinds, ['init', 'diamond'])
        self._gap_rows = sign < 0
        self.last_gap = float('nan')
        self._stats = {}

    def __call__(self, x0, p, lbg, ubg, lam_g0=None, lam_x0=None):
        H, grad, A, gq = self._lin(x0, p)
        gq = np.asarray(gq, dtype=float).ravel()
        lo, hi = self._sign * lbg, self._sign * ubg
        lo, hi = np.minimum(lo, hi) - gq, np.maximum(lo, hi) - gq
        sol = self._qp(h=H, g=grad, a=A, lba=lo, uba=hi)
        st = self._qp.stats()
        z = np.asarray(x0, dtype=float).ravel() + np.asarray(sol['x'], dtype=float).ravel()
        self._stats = {'success': bool(st.get('success', False)), 'iter_count': 1,
                       'return_status': f"hpipm {st.get('return_status', '')} in {st.get('iter_count', '?')} it"}
        f, g = self._eval(z, p)
        self.last_gap = gap = float(np.max(np.abs(np.asarray(g, dtype=float).ravel()[self._gap_rows])))
        self._stats['return_status'] += f', max gap {gap:.1e}'
        if not gap <= RTI_MAX_GAP:        # the linearisation is off: the robust solver retries from the same point
            self._stats['success'] = False
            self._stats['return_status'] += f' > {RTI_MAX_GAP:g}'
        return {'x': z, 'lam_g': self._sign * np.asarray(sol['lam_a'], dtype=float).ravel(),
                'lam_x': np.zeros(self._nz), 'f': f, 'g': g}

    def stats(self):
        return self._stats


@dataclass
class DrmpcParams:
    sample_time: float = 0.05          # delta [s]
    horizon_steps: int = 80            # N
    rho: float = 0.2                   # head-point offset [m]
    a: float = 1.0                     # diamond |u|/a + |w|/b <= 1: speed bound [m/s]
    b: float = 2.0                     # turn-rate bound [rad/s]
    P: np.ndarray = field(default_factory=lambda: np.diag([10.0, 10.0]))
    Q: np.ndarray = field(default_factory=lambda: np.diag([1.0, 1.0]))
    terminal_weight: float = 0.5       # seed: + 1/2 ||p_rf(N)||^2
    # Feasibility-guarantee constraints (seed 000). r, epsilon = None -> derived:
    # r = feasibility_radius(a, varrho, v_r_max, k1, k2), epsilon = epsilon_fraction * r.
    feasibility_enabled: bool = True
    r: float = None
    epsilon: float = None
    varrho: float = 0.1
    v_r_max: float = 0.3
    k1: float = 1.0
    k2: float = 1.0
    epsilon_fraction: float = 1.0
    # Solver (see the module docstring for the measured comparison).
    solver: str = 'sqp_qrqp+ipopt'     # 'fast+robust' pair or a single solver, see SOLVERS
    max_iter: int = 100                # robust (or single) solver iteration limit
    fast_max_iter: int = 10            # SQP iteration limit of the fast solver of a pair
    qp_max_iter: int = 10              # active-set iteration limit of each qrqp QP
    time_budget_fraction: float = 0.4  # wall-time budget of the primary solve, fraction of delta
    fast_budget_fraction: float = 0.3  # share of that budget the fast solver of a pair may use
    max_shifted_steps: int = 5         # fallback (1) is used for at most this many ticks in a row
    final_fallback: str = 'local_law'  # fallback (3) when no plan is left: 'local_law' or 'stop'
    tol: float = 1e-6
    check_tol: float = 1e-5            # accepted constraint violation of a returned solution
    solver_options: dict = None        # merged (recursively) into the robust solvers' options
    fast_solver_options: dict = None   # same for the fast solver

    @property
    def feasibility_r(self):
        if self.r is not None:
            return float(self.r)
        return feasibility_radius(self.a, self.varrho, self.v_r_max, self.k1, self.k2)

    @property
    def feasibility_epsilon(self):
        if self.epsilon is not None:
            return float(self.epsilon)
        return float(self.epsilon_fraction) * self.feasibility_r

    @property
    def time_budget_s(self):
        return float(self.time_budget_fraction) * float(self.sample_time)

    def validate(self):
        def finite(name, lo=None, hi=None, lo_open=True, hi_open=False):
            val = getattr(self, name)
            try:
                x = float(val)
            except (TypeError, ValueError):
                raise ValueError(f'{name} must be a number, got {val!r}') from None
            ok = math.isfinite(x)
            if lo is not None:
                ok = ok and (x > lo if lo_open else x >= lo)
            if hi is not None:
                ok = ok and (x < hi if hi_open else x <= hi)
            if not ok:
                lb = '' if lo is None else (f'({lo:g}' if lo_open else f'[{lo:g}')
                ub = '' if hi is None else (f'{hi:g})' if hi_open else f'{hi:g}]')
                rng = f'{lb or "(-inf"}, {ub or "inf)"}'
                raise ValueError(f'{name} must be finite and in {rng}, got {val!r}')
            return x

        finite('sample_time', 0.0)
        n = self.horizon_steps
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f'horizon_steps must be an integer >= 1, got {n!r}')
        finite('rho', 0.0)
        finite('a', 0.0)
        finite('b', 0.0)
        finite('terminal_weight', 0.0, lo_open=False)
        for name, pd in (('P', False), ('Q', True)):
            M = np.asarray(getattr(self, name), dtype=float)
            if M.shape != (2, 2) or not np.all(np.isfinite(M)):
                raise ValueError(f'{name} must be a finite 2x2 matrix, got shape {M.shape}')
            if not np.allclose(M, M.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(M).max())):
                raise ValueError(f'{name} must be symmetric')
            ev = np.linalg.eigvalsh(0.5 * (M + M.T)).min()
            if pd and not ev > 0.0:
                raise ValueError(f'{name} must be positive definite (min eigenvalue > 0), '
                                 f'got {ev:g}')
            if not pd and not ev >= 0.0:
                raise ValueError(f'{name} must be positive semidefinite (min eigenvalue >= 0), '
                                 f'got {ev:g}')
        if not isinstance(self.feasibility_enabled, (bool, np.bool_)):
            raise ValueError('feasibility_enabled must be a bool, '
                             f'got {self.feasibility_enabled!r}')
        finite('k1', 0.0)
        finite('k2', 0.0)
        if self.r is None:
            finite('varrho', 0.0, self.a, lo_open=False, hi_open=True)
            finite('v_r_max', 0.0, self.a / math.sqrt(2.0), lo_open=False, hi_open=True)
        else:
            finite('r', 0.0)
        r = self.feasibility_r
        if self.epsilon is None:
            finite('epsilon_fraction', 0.0, 1.0)
        else:
            finite('epsilon', 0.0, r)
        if self.final_fallback not in FINAL_FALLBACKS:
            raise ValueError(f'final_fallback must be one of {FINAL_FALLBACKS}, got {self.final_fallback!r}')
        if self.solver not in SOLVERS:
            raise ValueError(f'solver must be one of {SOLVERS}, got {self.solver!r}')
        for name, lo in (('max_iter', 1), ('fast_max_iter', 1), ('qp_max_iter', 1),
                         ('max_shifted_steps', 0)):
            it = getattr(self, name)
            if isinstance(it, bool) or not isinstance(it, (int, np.integer)) or it < lo:
                raise ValueError(f'{name} must be an integer >= {lo}, got {it!r}')
        finite('time_budget_fraction', 0.0)
        finite('fast_budget_fraction', 0.0, 1.0)
        for name in ('solver_options', 'fast_solver_options'):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), dict):
                raise ValueError(f'{name} must be a dict or None')
        finite('tol', 0.0)
        finite('check_tol', 0.0)
        return self


@dataclass
class MpcResult:
    u_tilde0: np.ndarray          # (2,) u~_f*(0) = (v, w) of the disturbance-free model
    command: np.ndarray           # (2,) executed u_f = u~_f*(0) - [d_hat, 0], inside the diamond
    success: bool                 # the primary solve succeeded (fallback == 'none')
    status: str                   # solver return status of the primary solve (+ fallback notes)
    fallback: str                 # 'none' | 'shifted_plan' | 'relaxed' | 'local_law' | 'stop'
    feasibility_active: bool      # activation flag after this tick (Extension 1)
    solve_time_s: float           # wall time of the whole solve() call, fallbacks included
    iterations: int               # solver iterations, all attempts of this call
    cost: float                   # objective of the executed plan (nan for 'local_law' and 'stop')
    predicted_p_rf: np.ndarray    # (N+1, 2) predicted error positions of the executed plan
    projected: bool               # the command was scaled onto the diamond
    u_tilde_plan: np.ndarray = None  # (N, 2) the executed plan u~_f[0..N-1]
    solver_used: str = ''         # solver that produced the plan ('' for shifted_plan / local_law / stop)


class DisturbanceRejectionMPC:
    """DRMPC of seed 000. Build once (NLP and solvers are created here, never per tick); call
    solve(p_rf, theta_rf, u_r, d_hat) every delta; reset() to forget warm start, last plan and the
    feasibility activation flag.

    Public state: ``params`` (validated copy read at construction), ``N``, ``feasibility_active``
    (Extension 1 flag; may be set by tools that replay recorded ticks), ``counters`` (dict: one
    entry per fallback name, 'projected', 'solves', 'retries' = fast-solver failures retried by the
    robust solver), ``rollout(p0, theta0, u_r, plan)`` (the MPC's Euler model) and
    ``feasibility_satisfied(predicted_p_rf, tol)``.
    """

    NX, NU, NP = 3, 2, 6

    def __init__(self, params=None, warmup=True):
        self.params = (params or DrmpcParams()).validate()
        p = self.params
        self.N = int(p.horizon_steps)
        self._r = p.feasibility_r
        self._eps = p.feasibility_epsilon
        self._build()
        self.counters = {k: 0 for k in FALLBACKS}
        self.counters['projected'] = 0
        self.counters['solves'] = 0
        self.counters['retries'] = 0
        self.reset()
        if warmup:
            # Two throw-away solves (cold: robust solver, then warm: fast solver) so that
            # first-call allocations are not paid inside the control loop.
            for _ in range(2):
                self.solve([0.5, 0.5], 0.3, [0.3, 0.1], 0.0)
            for k in self.counters:
                self.counters[k] = 0
        self.reset()

    # ------------------------------------------------------------------ construction
    def _dynamics(self, x, u, par):
        p = self.params
        dt, rho = p.sample_time, p.rho
        px, py, th = x[0], x[1], x[2]
        v, w = u[0], u[1]
        vr, wr = par[3], par[4]
        urf0 = vr * ca.cos(th) - v
        urf1 = vr * ca.sin(th) - rho * w
        xn = ca.vertcat(px + dt * (w * py + urf0), py + dt * (-w * px + urf1), th + dt * (wr - w))
        return xn, ca.vertcat(urf0, urf1)

    def _build(self):
        p = self.params
        N, nx, nu = self.N, self.NX, self.NU
        Pm = ca.DM(np.asarray(p.P, dtype=float))
        Qm = ca.DM(np.asarray(p.Q, dtype=float))
        par = ca.SX.sym('par', self.NP)        # [p0x, p0y, theta0, v_r, w_r, d_hat]
        X = [ca.SX.sym(f'x{k}', nx) for k in range(N + 1)]
        U = [ca.SX.sym(f'u{k}', nu) for k in range(N)]
        zs, g, lbg, ubg, eq = [], [], [], [], []
        g_kind = []                  # (stage, kind, component) per row: warm-start shifting
        feas_rows, feas_bounds = [], []

        def add(expr, lo, hi, kind, stage):
            n = expr.shape[0]
            g.append(expr)
            lbg.extend([lo] * n)
            ubg.extend([hi] * n)
            eq.extend([lo == hi] * n)
            g_kind.extend((stage, kind, i) for i in range(n))

        def add_feas(expr, bound, kind, stage):
            add(expr, -ca.inf, ca.inf, kind, stage)     # switched on by the bound in ubg
            feas_rows.append(len(lbg) - 1)
            feas_bounds.append(bound)

        J = 0
        # The cost as a sum of squares J = ||R||^2 (R: P^1/2 p_k, Q^1/2 u_rf[k], terminal_weight^1/2 p_N): the
        # real-time iteration's Gauss-Newton Hessian 2 R_z' R_z.
        Ph, Qh = ca.DM(_psd_sqrt(p.P)), ca.DM(_psd_sqrt(p.Q))
        residuals = []
        dm = 1.0 - DIAMOND_MARGIN
        for k in range(N):
            zs += [X[k], U[k]]
            xn, urf = self._dynamics(X[k], U[k], par)
            pk = X[k][0:2]
            J += ca.mtimes([pk.T, Pm, pk]) + ca.mtimes([urf.T, Qm, urf])
            residuals += [ca.mtimes(Ph, pk), ca.mtimes(Qh, urf)]
            # gap_k first, then the path rows of stage k (the order fatrop requires).
            add(X[k + 1] - xn, 0.0, 0.0, 'gap', k)
            if k == 0:
                add(X[0] - par[0:3], 0.0, 0.0, 'init', 0)
            add(ca.vertcat(*diamond_rows(U[k][0], U[k][1], par[5], p.a, p.b)), -dm, dm,
                'diamond', k)
            if k >= 1:
                add_feas(ca.sumsqr(pk), (self._r * N / k) ** 2, 'feas', k)
        zs.append(X[N])
        pN = X[N][0:2]
        J += p.terminal_weight * ca.sumsqr(pN)
        residuals.append(math.sqrt(p.terminal_weight) * pN)
        add_feas(ca.sumsqr(pN), self._eps ** 2, 'term', N)

        z = ca.vertcat(*zs)
        gv = ca.vertcat(*g)
        self.nz = z.shape[0]
        self.ng = gv.shape[0]
        self._lbg = np.array(lbg, dtype=float)
        self._ubg_off = np.array(ubg, dtype=float)
        self._ubg_on = self._ubg_off.copy()
        self._ubg_on[feas_rows] = feas_bounds
        self._feas_rows = np.array(feas_rows)
        self._feas_bounds = np.array(feas_bounds)
        self._eq = np.array(eq)
        self._act_tol = 1e-6

        # z index maps: x_k at [5k, 5k+3), u_k at [5k+3, 5k+5), x_N at 5N.
        self._ix = np.array([[5 * k + i for i in range(3)] for k in range(N + 1)])
        self._iu = np.array([[5 * k + 3 + i for i in range(2)] for k in range(N)])
        # Shift maps: new[i] = old[src[i]] (the last stage repeats itself).
        zsrc = np.arange(self.nz)
        zsrc[self._ix[:-1].ravel()] = self._ix[1:].ravel()
        zsrc[self._iu[:-1].ravel()] = self._iu[1:].ravel()
        self._zshift = zsrc
        pos = {kd: i for i, kd in enumerate(g_kind)}
        gsrc = np.arange(self.ng)
        for i, (k, kind, c) in enumerate(g_kind):
            j = pos.get((k + 1, kind, c))
            if j is not None:
                gsrc[i] = j
        self._gshift = gsrc

        nlp = {'x': z, 'p': par, 'f': J, 'g': gv}
        self._eval = ca.Function('eval', [z, par], [J, gv])
        self._deadline = _Deadline()
        names = self.params.solver.split('+')
        self._fast = None
        if names[0] == 'rti_hpipm':
            kinds = [kind for _, kind, _ in g_kind]
            self._fast = (names[0], _RealTimeIteration(self, z, par, ca.vertcat(*residuals), gv, kinds))
        elif len(names) == 2:
            self._fast = (names[0], self._make_solver(nlp, names[0], 'fast'))
        robust = names[-1]
        self._warm = (robust, self._make_solver(nlp, robust, 'warm'))
        # IPOPT gets a second instance tuned for cold starts; other solvers share one.
        self._cold = ((robust, self._make_solver(nlp, robust, 'cold')) if robust == 'ipopt'
                      else self._warm)

    def _make_solver(self, nlp, name, role):
        p = self.params
        plugin, opts = self._solver_opts(name, p.fast_max_iter if role == 'fast' else p.max_iter,
                                         role)
        extra = p.fast_solver_options if role == 'fast' else p.solver_options
        if extra:
            opts = _merge(opts, extra)
        return ca.nlpsol(f'drmpc_{name}_{role}', plugin, nlp, opts)

    def _solver_opts(self, name, max_iter, role):
        p = self.params
        common = {'expand': True, 'error_on_fail': False, 'print_time': False}
        if name != 'fatrop':
            common['iteration_callback'] = self._deadline   # stops the solver at the deadline
        if name == 'ipopt':
            opts = dict(common)
            ip = {'print_level': 0, 'sb': 'yes', 'max_iter': int(max_iter), 'tol': p.tol,
                  'acceptable_tol': 1e-4, 'acceptable_iter': 5,
                  'max_wall_time': p.time_budget_s,         # backstop; the callback is tighter
                  'hessian_approximation': 'exact', 'linear_solver': 'mumps'}
            if role == 'warm':
                # Near a known solution: start with a small barrier parameter from the shifted
                # primal-dual point (2 iterations typical in the closed loop).
                ip.update({'warm_start_init_point': 'yes', 'warm_start_bound_push': 1e-6,
                           'warm_start_mult_bound_push': 1e-6, 'mu_init': 1e-3})
            else:
                ip.update({'mu_init': 0.1})                 # IPOPT default: best from cold
            opts['ipopt'] = ip
            return 'ipopt', opts
        if name == 'fatrop':
            opts = dict(common)
            opts['structure_detection'] = 'auto'
            opts['equality'] = [bool(e) for e in self._eq]
            opts['fatrop'] = {'print_level': 0, 'max_iter': int(max_iter), 'tol': p.tol}
            return 'fatrop', opts
        qp = name.split('_', 1)[1]
        qpo = {'error_on_fail': False}
        if qp == 'qrqp':
            qpo.update({'print_iter': False, 'print_header': False, 'print_info': False,
                        'max_iter': int(p.qp_max_iter)})
        elif qp == 'osqp':
            qpo.update({'osqp': {'verbose': False, 'eps_abs': 1e-8, 'eps_rel': 1e-8,
                                 'polish': True}, 'warm_start_primal': True})
        opts = dict(common)
        # Exact Hessian, no convexification: with 'regularize' / 'eigen-clip' the SQP lost its
        # local quadratic convergence (30 iterations, not converged, instead of 5 from cold).
        opts.update({'qpsol': qp, 'qpsol_options': qpo, 'max_iter': int(max_iter),
                     'hessian_approximation': 'exact', 'tol_pr': p.tol, 'tol_du': p.tol,
                     'print_header': False, 'print_iteration': False, 'print_status': False})
        return 'sqpmethod', opts

    # ------------------------------------------------------------------ state
    def reset(self):
        """Forget the warm start, the last plan and the feasibility activation flag."""
        self.feasibility_active = False
        self._guess = None         # (z, lam_g, lam_x) for the next solve, or None (cold)
        self._plan = None          # (N, 2) last computed plan
        self._plan_age = 0         # ticks since it was computed
        self._relaxed_iterate = None   # while stopped: the relaxed solve's last finite iterate, resumed next tick

    # ------------------------------------------------------------------ helpers
    def _cold_guess(self, x0, u_r, d_hat):
        """Rollout of the saturated local feedback law (k1, k2), consistent with the dynamics.

        World-frame head-point tracking p_f' = p_r' + K (p_r - p_f) with K = diag(k1, k2) reads,
        in the follower frame, [v, rho w] = v_r [cos theta_rf, sin theta_rf] + K p_rf (then
        d/dt ||p_rf||^2 = -2 p_rf' K p_rf). (v - d_hat, w) is scaled into the diamond.
        """
        p = self.params
        dt, rho, a, b = p.sample_time, p.rho, p.a, p.b
        k1, k2 = float(p.k1), float(p.k2)
        vr, wr = float(u_r[0]), float(u_r[1])
        N = self.N
        xs = np.empty((N + 1, 3))
        plan = np.empty((N, 2))
        px, py, th = float(x0[0]), float(x0[1]), float(x0[2])
        xs[0] = px, py, th
        lim = 1.0 - 1e-3
        for k in range(N):
            v = vr * math.cos(th) + k1 * px - d_hat
            w = (vr * math.sin(th) + k2 * py) / rho
            m = abs(v) / a + abs(w) / b
            if m > lim:
                v, w = v * lim / m, w * lim / m
            v += d_hat
            plan[k] = v, w
            u0 = vr * math.cos(th) - v
            u1 = vr * math.sin(th) - rho * w
            px, py, th = px + dt * (w * py + u0), py + dt * (-w * px + u1), th + dt * (wr - w)
            xs[k + 1] = px, py, th
        return self._pack(xs, plan)

    def rollout(self, p0, theta0, u_r, plan):
        """Euler rollout of the MPC model for a plan (N, 2); returns (N+1, 3) [p_rf, theta_rf]."""
        p = self.params
        dt, rho = p.sample_time, p.rho
        vr, wr = float(u_r[0]), float(u_r[1])
        out = np.empty((plan.shape[0] + 1, 3))
        px, py, th = float(p0[0]), float(p0[1]), float(theta0)
        out[0] = px, py, th
        for k, (v, w) in enumerate(plan):
            u0 = vr * math.cos(th) - v
            u1 = vr * math.sin(th) - rho * w
            px, py, th = px + dt * (w * py + u0), py + dt * (-w * px + u1), th + dt * (wr - w)
            out[k + 1] = px, py, th
        return out

    def feasibility_satisfied(self, predicted_p_rf, tol=0.0):
        """The seed's feasibility constraints on a predicted (N+1, 2) trajectory (k = 1..N)."""
        n2 = np.sum(np.asarray(predicted_p_rf)[1:] ** 2, axis=1)
        return bool(np.all(n2 <= self._feas_bounds + tol))

    def _diamond_ok(self, plan, d_hat, tol):
        p = self.params
        m = np.abs(plan[:, 0] - d_hat) / p.a + np.abs(plan[:, 1]) / p.b
        return bool(np.all(m <= 1.0 + tol))

    def _attempt(self, solver, par, guess, ubg):
        """One solver call: (ok, status, iters, z, lam_g, lam_x, cost, finite)."""
        z0, lam_g0, lam_x0 = guess
        args = {'x0': z0, 'p': par, 'lbg': self._lbg, 'ubg': ubg}
        if lam_g0 is not None:
            args['lam_g0'] = lam_g0
            args['lam_x0'] = lam_x0
        try:
            sol = solver(**args)
        except RuntimeError as ex:       # e.g. a QP solver refusing a non-convex subproblem
            msg = str(ex).strip().splitlines()
            return False, f'solver exception: {msg[-1] if msg else ex!r}', 0, None, None, None, \
                float('nan'), False
        st = solver.stats()
        status = str(st.get('return_status', ''))
        iters = int(st.get('iter_count', 0))
        ok = bool(st.get('success', False))
        z = np.asarray(sol['x'], dtype=float).ravel()
        lam_g = np.asarray(sol['lam_g'], dtype=float).ravel()
        lam_x = np.asarray(sol['lam_x'], dtype=float).ravel()
        cost = float(sol['f'])
        finite = bool(np.all(np.isfinite(z)) and math.isfinite(cost)
                      and np.all(np.isfinite(lam_g)) and np.all(np.isfinite(lam_x)))
        if ok and not finite:
            ok, status = False, f'non-finite solution ({status})'
        if finite:
            # the real-time iteration evaluated g at its answer already (one CasADi call fewer: ~0.1 ms)
            gval = np.asarray(sol['g'] if isinstance(solver, _RealTimeIteration) else self._eval(z, par)[1],
                              dtype=float).ravel()
            if ok:
                # Float tolerance check of the returned point against all constraints (a real-time iteration's
                # against its linear rows: its gaps and norm rows hold to first order only, by design).
                rows = getattr(solver, 'checked_rows', slice(None))
                viol = float(np.max(np.maximum(self._lbg - gval, gval - ubg)[rows]))
                if viol > self.params.check_tol:
                    ok, status = False, f'constraint violation {viol:.2e} > check_tol ({status})'
            # Keep the multipliers of active inequality rows only (also for failed iterates kept
            # as warm starts): an interior-point point has small non-zero multipliers on every
            # inequality, which an active-set QP (qrqp) would read as "all active" and fail on.
            act = (gval - self._lbg <= self._act_tol) | (ubg - gval <= self._act_tol) | self._eq
            lam_g = np.where(act, lam_g, 0.0)
        return ok, status, iters, z, lam_g, lam_x, cost, finite

    def _solve_nlp(self, par, guess, ubg, warm, t0):
        """Primary solve. Warm: fast solver (if a pair), its failure retried by the robust warm
        solver from the same guess; cold: the robust cold solver. Deadline: t0 + time budget."""
        prm = self.params
        budget = prm.time_budget_s
        tries = []
        if warm:
            if self._fast is not None:
                tries.append((self._fast, t0 + prm.fast_budget_fraction * budget))
            tries.append((self._warm, t0 + budget))
        else:
            tries.append((self._cold, t0 + budget))
        status, iters, used, last, ok = [], 0, '', None, False
        for i, ((name, solver), deadline) in enumerate(tries):
            self._deadline.deadline = deadline
            ok, st, it, z, lg, lx, cost, finite = self._attempt(solver, par, guess, ubg)
            iters += it
            status.append(f'{name}: {st}')
            if finite:
                last = (z, lg, lx)
            if ok:
                used = name
                break
            if i + 1 < len(tries):
                self.counters['retries'] += 1
        elapsed = time.perf_counter() - t0
        if ok and elapsed > budget:
            ok = False
            status.append(f'time budget exceeded ({elapsed * 1e3:.2f} ms > {budget * 1e3:.2f} ms)')
        out = (z, lg, lx, cost) if ok else None
        return ok, '; '.join(status), iters, used, out, last

    # ------------------------------------------------------------------ main entry
    def solve(self, p_rf, theta_rf, u_r, d_hat):
        """One DRMPC tick. p_rf (2,), theta_rf, u_r (2,) = (v_r, w_r), d_hat: finite floats.

        Raises ValueError on non-finite or wrongly sized input (the caller handles bad input).
        """
        t_start = time.perf_counter()
        p_rf = np.asarray(p_rf, dtype=float).ravel()
        u_r = np.asarray(u_r, dtype=float).ravel()
        if p_rf.shape != (2,):
            raise ValueError(f'p_rf must have 2 elements, got {p_rf.size}')
        if u_r.shape != (2,):
            raise ValueError(f'u_r must have 2 elements, got {u_r.size}')
        try:
            theta_rf = float(np.asarray(theta_rf, dtype=float).reshape(()))
            d_hat = float(np.asarray(d_hat, dtype=float).reshape(()))
        except (TypeError, ValueError):
            raise ValueError('theta_rf and d_hat must be scalars') from None
        if not (np.all(np.isfinite(p_rf)) and np.all(np.isfinite(u_r))
                and math.isfinite(theta_rf) and math.isfinite(d_hat)):
            raise ValueError('p_rf, theta_rf, u_r and d_hat must be finite')

        prm = self.params
        N = self.N
        par = np.array([p_rf[0], p_rf[1], theta_rf, u_r[0], u_r[1], d_hat])
        x0 = par[0:3]
        use_feas = prm.feasibility_enabled and self.feasibility_active
        ubg = self._ubg_on if use_feas else self._ubg_off
        warm = self._guess is not None
        if warm:
            z0, lg0, lx0 = self._guess
            z0 = z0.copy()
            z0[self._ix[0]] = x0
        else:
            z0, lg0, lx0 = self._cold_guess(x0, u_r, d_hat), None, None
        guess = (z0, lg0, lx0)

        self.counters['solves'] += 1
        ok, status, iters, used, out, last = self._solve_nlp(par, guess, ubg, warm, t_start)
        fallback = 'none'
        if ok:
            z, lam_g, lam_x, cost = out
        else:
            # (1) the previous plan, shifted
            if (self._plan is not None and self._plan_age < prm.max_shifted_steps
                    and self._plan_age + 1 < N):
                cand = self._plan[self._plan_age + 1:]
                if self._diamond_ok(cand, d_hat, 0.0):
                    fallback = 'shifted_plan'
                    self._plan_age += 1
                    plan = np.vstack([cand, np.repeat(cand[-1:], self._plan_age, axis=0)])
                    xs = self.rollout(p_rf, theta_rf, u_r, plan)
                    pred = xs[:, 0:2]
                    cost = float(self._eval(self._pack(xs, plan), par)[0])
                    if warm:
                        self._guess = tuple(None if v is None else v[s] for v, s in zip(
                            self._guess, (self._zshift, self._gshift, self._zshift)))
            # (2) the problem without the feasibility rows, cold start, robust solver
            if fallback == 'none':
                t1 = time.perf_counter()
                self._deadline.deadline = t1 + prm.time_budget_s
                # Stopped on the previous tick too: resume that relaxed solve from where its deadline cut it
                # (warm, with its multipliers) instead of starting cold again. A cold solve that never fits in
                # the budget (a slower machine: IPOPT from cold at N = 80 takes ~23 ms against a 20 ms budget
                # here, 2-3x that on a slow day) otherwise leaves the robot stopped for good while the leader
                # drives away (seen in a fresh-clone test run; test_drmpc_edges.py reproduces it with a slow
                # clock). The stopped robot's state moves little between ticks, so SQP iterations add up across
                # ticks (a resumed IPOPT restarts its barrier homotopy each time and did not get out).
                resume = self._relaxed_iterate
                if resume is not None:
                    z_r = resume[0].copy()
                    z_r[self._ix[0]] = x0
                    relaxed, rguess = self._fast or self._warm, (z_r, resume[1], resume[2])
                else:
                    relaxed, rguess = self._cold, (self._cold_guess(x0, u_r, d_hat), None, None)
                ok2, st2, it2, z, lam_g, lam_x, cost, fin2 = self._attempt(relaxed[1], par, rguess, self._ubg_off)
                iters += it2
                el2 = time.perf_counter() - t1
                if ok2 and el2 > prm.time_budget_s:
                    ok2, st2 = False, f'time budget exceeded ({el2 * 1e3:.2f} ms; {st2})'
                status += f" | relaxed {relaxed[0]}{' (resumed)' if resume is not None else ''}: {st2}"
                if fin2:
                    last = (z, lam_g, lam_x)
                self._relaxed_iterate = (z, lam_g, lam_x) if fin2 and not ok2 else None
                if ok2:
                    fallback, used = 'relaxed', relaxed[0]
            # (3) the local feedback law: the robot keeps following while no solve fits
            if fallback == 'none' and prm.final_fallback == 'local_law':
                law = self._cold_guess(x0, u_r, d_hat)
                if np.all(np.isfinite(law)):
                    fallback = 'local_law'
                    plan = law[self._iu]
                    pred = law[self._ix][:, 0:2]
                    cost = float('nan')
                    self._guess = (law[self._zshift], None, None)   # the next primary solve: the law's rollout, shifted
                    self._plan = None
            # (3') stop
            if fallback == 'none':
                fallback = 'stop'
                plan = np.tile([d_hat, 0.0], (N, 1))
                pred = self.rollout(p_rf, theta_rf, u_r, plan)[:, 0:2]
                cost = float('nan')
                # Continue from the last finite iterate next tick (progress across ticks while
                # stopped), unshifted since nothing of it was executed.
                self._guess = last
                self._plan = None
        if fallback not in ('local_law', 'stop'):
            self._relaxed_iterate = None
        if fallback in ('none', 'relaxed'):
            plan = z[self._iu]
            pred = z[self._ix][:, 0:2]
            self._guess = (z[self._zshift], lam_g[self._gshift], lam_x[self._zshift])
            self._plan, self._plan_age = plan, 0
            if (fallback == 'none' and prm.feasibility_enabled and not self.feasibility_active
                    and self.feasibility_satisfied(pred)):
                self.feasibility_active = True     # Extension 1: from now on, always on
        self.counters[fallback] += 1

        u0 = np.array(plan[0], dtype=float)
        cmd = u0 - np.array([d_hat, 0.0])          # compound execution
        m = abs(cmd[0]) / prm.a + abs(cmd[1]) / prm.b
        projected = bool(m > 1.0)
        if projected:
            cmd = cmd / m
            self.counters['projected'] += 1
        return MpcResult(u_tilde0=u0, command=cmd, success=(fallback == 'none'), status=status,
                         fallback=fallback, feasibility_active=bool(self.feasibility_active),
                         solve_time_s=time.perf_counter() - t_start, iterations=iters,
                         cost=cost, predicted_p_rf=np.array(pred), projected=projected,
                         u_tilde_plan=np.array(plan), solver_used=used)

    def _pack(self, xs, plan):
        z = np.empty(self.nz)
        z[self._ix.ravel()] = xs.ravel()
        z[self._iu.ravel()] = plan.ravel()
        return z
