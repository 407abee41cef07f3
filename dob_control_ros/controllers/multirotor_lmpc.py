"""Offset-free linear MPC for multirotor position control (seed 002, slides "Linear MPC" and the CVXGEN
listing), solved with ProxSuite. Pure numpy/scipy/proxsuite; no ROS.

Model (models/multirotor.linear_position_model, zero-order hold at the prediction step dt):
    x = [p, v, I_phi, I_theta],  u = [I_phi_ref, I_theta_ref, T],  x_{k+1} = A x_k + B u_k + B_d d
with T the mass-normalised thrust deviation from hover and d = F_ext / m the observer's estimate, held over the
horizon (the seed's F_ext,k+1 = F_ext,k).

Cost (the CVXGEN listing, horizon N = T + 1 steps):
    sum_{k=0}^{N-1} |x_k - x_ss,k|_Q^2 + |u_k - u_ss,k|_R^2 + |u_k - u_{k-1}|_Rdelta^2  +  |x_N - x_ss,N|_P^2
with u_{-1} the previously applied input and P the DARE solution of (A, B, Q, R) (the infinite-horizon cost of
the unconstrained LQR: the seed leaves P open). Input box u_min <= u_k <= u_max.

Targets (x_ss, u_ss): the seed's steady-state system
    [A - I  B] [x_ss]   [-B_d d]
    [  C    0] [u_ss] = [  r   ]           (C selects p)
for a constant reference; for a moving reference (p_r, v_r, a_r per step) the same equations with the
reference's velocity and acceleration: v_ss = v_r, the angles that give a_r against drag and d, u_ss the angle
references that hold them (I_phi = k_phi I_phi_ref at rest). For a_r = v_r = 0 both agree
(test_multirotor_mpc.py checks it against the seed's system solved as printed).

Two QP forms, same solution (measured in benchmarks/bench_multirotor_mpc.py): 'condensed' (U only, dense,
box constraints; the Hessian is fixed, so only the gradient changes per solve) and 'sparse' (U and X with the
dynamics as equalities).
"""
import math
import time
from dataclasses import dataclass

import numpy as np
import proxsuite
from scipy.linalg import solve_discrete_are

from dob_control_ros.models.multirotor import discretise, linear_position_model

FORMULATIONS = ('condensed', 'sparse')


@dataclass(frozen=True)
class LinearMpcResult:
    """u0: the first input [I_phi_ref, I_theta_ref, T] (rad, rad, m/s^2); plan_x (N+1, 8) and plan_u (N, 3)
    the predicted trajectory; status 'solved' | a ProxSuite status; success: usable (solved, finite)."""
    u0: np.ndarray
    plan_x: np.ndarray
    plan_u: np.ndarray
    solve_time_s: float
    iterations: int
    status: str
    success: bool


def reference_targets(model, p_r, v_r, a_r, d):
    """(x_ss (M, 8), u_ss (M, 3)) for reference positions, velocities, accelerations (M, 3) and the disturbance
    d (3,) [m/s^2]: the states and inputs that follow the reference at rest in the angle dynamics."""
    p_r, v_r, a_r = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (p_r, v_r, a_r))
    drag = np.asarray(model.drag)
    need = a_r + drag * v_r - np.asarray(d, dtype=float)       # what thrust and tilt must supply
    i_theta = need[:, 0] / model.g
    i_phi = -need[:, 1] / model.g
    x_ss = np.column_stack([p_r, v_r, i_phi, i_theta])
    u_ss = np.column_stack([i_phi / model.roll_gain, i_theta / model.pitch_gain, need[:, 2]])
    return x_ss, u_ss


def seed_steady_state(A, B, Bd, d, r):
    """The seed's target as printed, solved: [[A - I, B], [C, 0]] [x; u] = [-B_d d; r], C = [I 0] (p)."""
    n, m = A.shape[0], B.shape[1]
    C = np.hstack([np.eye(3), np.zeros((3, n - 3))])
    M = np.block([[A - np.eye(n), B], [C, np.zeros((3, m))]])
    sol = np.linalg.lstsq(M, np.concatenate([-Bd @ np.asarray(d, float), np.asarray(r, float)]), rcond=None)[0]
    return sol[:n], sol[n:]


class LinearMpc:
    def __init__(self, model, dt=0.1, horizon=19, q_x=(40, 40, 60, 20, 20, 25, 20, 20), r_u=(35, 35, 2),
                 r_delta=(0.3, 0.3, 0.0025), u_min=None, u_max=None, formulation='condensed', max_iter=200,
                 eps_abs=1e-6):
        if formulation not in FORMULATIONS:
            raise ValueError(f'formulation must be one of {FORMULATIONS}, got {formulation!r}')
        if int(horizon) < 1:
            raise ValueError(f'horizon must be >= 1 step, got {horizon}')
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'prediction step dt must be > 0, got {dt}')
        self.model, self.dt, self.N, self.formulation = model, float(dt), int(horizon), formulation
        self.A, self.B, self.Bd = discretise(*linear_position_model(model), dt)
        self.Q = np.diag(self._vec(q_x, 8, 'q_x', zero_ok=True))
        self.R = np.diag(self._vec(r_u, 3, 'r_u'))
        self.Rd = np.diag(self._vec(r_delta, 3, 'r_delta', zero_ok=True))
        self.P = solve_discrete_are(self.A, self.B, self.Q, self.R)
        g = model.g
        self.u_min = np.array([-math.radians(20), -math.radians(20), -0.5 * g]) if u_min is None else np.asarray(u_min, float)
        self.u_max = np.array([math.radians(20), math.radians(20), 0.5 * g]) if u_max is None else np.asarray(u_max, float)
        if self.u_min.shape != (3,) or self.u_max.shape != (3,) or np.any(self.u_min >= self.u_max):
            raise ValueError(f'input bounds: 3 values each with u_min < u_max, got {self.u_min}, {self.u_max}')
        self.max_iter, self.eps_abs = int(max_iter), float(eps_abs)
        self._build()
        self.warm = None

    @staticmethod
    def _vec(v, n, name, zero_ok=False):
        v = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(v)) or np.any(v < 0) or (not zero_ok and np.any(v <= 0)):
            raise ValueError(f'{name}: {n} finite values {">= 0" if zero_ok else "> 0"}, got {v}')
        return v

    def lqr_gain(self):
        """K of the unconstrained infinite-horizon law u = u_ss - K (x - x_ss) (the safety chain's fallback)."""
        return np.linalg.solve(self.R + self.B.T @ self.P @ self.B, self.B.T @ self.P @ self.A)

    # ------------------------------------------------------------------ QP set-up
    def _build(self):
        A, B, Bd, N = self.A, self.B, self.Bd, self.N
        n, m = 8, 3
        # X = [x_1..x_N] = Sx x0 + Su U + Sd d
        Sx = np.zeros((N * n, n))
        Su = np.zeros((N * n, N * m))
        Sd = np.zeros((N * n, 3))
        Ak = np.eye(n)
        for k in range(N):
            Ak = A @ Ak
            Sx[k * n:(k + 1) * n] = Ak
        for k in range(N):
            for j in range(k + 1):
                Su[k * n:(k + 1) * n, j * m:(j + 1) * m] = np.linalg.matrix_power(A, k - j) @ B
            Sd[k * n:(k + 1) * n] = (Sd[(k - 1) * n:k * n] if k else 0) + (np.linalg.matrix_power(A, k) @ Bd)
        self.Sx, self.Su, self.Sd = Sx, Su, Sd
        Qbar = np.kron(np.eye(N), self.Q)
        Qbar[-n:, -n:] = self.P
        Rbar = np.kron(np.eye(N), self.R)
        D = np.eye(N * m) - np.eye(N * m, k=-m)                # (D U)_k = u_k - u_{k-1}, u_{-1} from e
        Rdbar = np.kron(np.eye(N), self.Rd)
        self.Qbar, self.Rbar, self.D, self.Rdbar = Qbar, Rbar, D, Rdbar
        self.H = Su.T @ Qbar @ Su + Rbar + D.T @ Rdbar @ D
        self.H = 0.5 * (self.H + self.H.T)
        lb, ub = np.tile(self.u_min, N), np.tile(self.u_max, N)
        if self.formulation == 'condensed':
            self.qp = proxsuite.proxqp.dense.QP(N * m, 0, 0, True)
            self.qp.settings.eps_abs = self.eps_abs
            self.qp.settings.max_iter = self.max_iter
            self.qp.init(self.H, np.zeros(N * m), None, None, None, None, None, lb, ub)
        else:
            self._build_sparse(lb, ub)

    def _build_sparse(self, lb, ub):
        """z = [U (N m), X (N n)]; equalities x_{k+1} - A x_k - B u_k = B_d d (+ A x0 for k = 0)."""
        import scipy.sparse as sp
        A, B, N = self.A, self.B, self.N
        n, m = 8, 3
        nz = N * (m + n)
        Hs = np.zeros((nz, nz))
        Hs[:N * m, :N * m] = self.Rbar + self.D.T @ self.Rdbar @ self.D
        Hs[N * m:, N * m:] = self.Qbar
        Aeq = np.zeros((N * n, nz))
        for k in range(N):
            Aeq[k * n:(k + 1) * n, N * m + k * n:N * m + (k + 1) * n] = np.eye(n)
            Aeq[k * n:(k + 1) * n, k * m:(k + 1) * m] = -B
            if k:
                Aeq[k * n:(k + 1) * n, N * m + (k - 1) * n:N * m + k * n] = -A
        self.Hs, self.Aeq = sp.csc_matrix(Hs), sp.csc_matrix(Aeq)
        C = sp.hstack([sp.eye(N * m), sp.csc_matrix((N * m, N * n))]).tocsc()
        self.qp = proxsuite.proxqp.sparse.QP(nz, N * n, N * m)
        self.qp.settings.eps_abs = self.eps_abs
        self.qp.settings.max_iter = self.max_iter
        self.qp.init(self.Hs, np.zeros(nz), self.Aeq, np.zeros(N * n), C, lb, ub)

    # ------------------------------------------------------------------ solve
    def solve(self, x0, d, x_ss, u_ss, u_prev):
        """One MPC solve. x0 (8,), d (3,), x_ss (N+1, 8) and u_ss (N, 3) the targets of steps 0..N / 0..N-1,
        u_prev (3,) the input applied before. Returns a LinearMpcResult (never raises for a numerical failure:
        success False)."""
        N, n, m = self.N, 8, 3
        x0, d, u_prev = (np.asarray(a, dtype=float) for a in (x0, d, u_prev))
        Xr = np.asarray(x_ss, dtype=float)[1:N + 1].reshape(-1)
        Ur = np.asarray(u_ss, dtype=float)[:N].reshape(-1)
        e = np.zeros(N * m)
        e[:m] = u_prev
        free = self.Sx @ x0 + self.Sd @ d
        t0 = time.perf_counter()
        try:
            if self.formulation == 'condensed':
                g = self.Su.T @ self.Qbar @ (free - Xr) - self.Rbar @ Ur - self.D.T @ self.Rdbar @ e
                self.qp.update(g=g)
                self.qp.solve()
                U = np.array(self.qp.results.x)
                X = (free + self.Su @ U).reshape(N, n)
            else:
                gz = np.concatenate([-self.Rbar @ Ur - self.D.T @ self.Rdbar @ e, -self.Qbar @ Xr])
                b = np.tile(self.Bd @ d, N)
                b[:n] += self.A @ x0
                self.qp.update(g=gz, b=b)
                self.qp.solve()
                z = np.array(self.qp.results.x)
                U, X = z[:N * m], z[N * m:].reshape(N, n)
            info = self.qp.results.info
            status = str(info.status).split('.')[-1]
            iters = int(info.iter)
        except (ValueError, RuntimeError) as exc:
            return LinearMpcResult(np.full(3, np.nan), np.full((N + 1, n), np.nan), np.full((N, m), np.nan),
                                   time.perf_counter() - t0, 0, f'exception: {exc}', False)
        elapsed = time.perf_counter() - t0
        U = U.reshape(N, m)
        ok = status == 'PROXQP_SOLVED' and bool(np.all(np.isfinite(U)))
        if ok:
            # Warm start from the previous solution only once there is one: ProxSuite 0.8's dense solver with box
            # constraints segfaults when asked to warm start its very first solve (measured here).
            self.qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        return LinearMpcResult(U[0].copy(), np.vstack([x0, X]), U, elapsed, iters,
                               'solved' if ok else status, ok)
