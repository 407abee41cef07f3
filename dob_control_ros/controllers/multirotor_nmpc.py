"""Nonlinear MPC for multirotor position control (seed 002, slides "Nonlinear MPC" and the ACADO listing): multiple
shooting over the seed's f(x, u), a Gauss-Newton SQP whose QPs are condensed onto the inputs (the listing's
FULL_CONDENSING_N2) and solved with ProxSuite, with a real-time-iteration option. CasADi builds the model, the
RK4 integrator and every Jacobian; numpy condenses. No ROS.

    x = [p, v, phi, theta, psi]   (ZYX Euler angles of the body)      u = [phi_ref, theta_ref, T]
    x' = f(x, u; yaw_rate, d)     (models/multirotor.nonlinear_position_model: z_axis(phi, theta, psi) T - g e_z
                                   - drag v + d, first-order roll/pitch, psi' = yaw_rate)
    stage residual h(x, u) = [p, v, phi, theta, phi_ref, theta_ref, z_axis_z T - g] - h_ref,  terminal [p, v] - ref
    (the listing's h and hN), weights W, W_N; bounds |phi_ref|, |theta_ref| <= tilt_max (the listing: 45 deg),
    g/2 <= T <= 1.5 g.

One SQP iteration at the current guess (X, U): the shooting gaps c_k = F(x_k, u_k) - x_{k+1} and sensitivities
A_k, B_k; the linearised x_0 = x_hat; dx_k expressed in dU (condensing); the Gauss-Newton QP
    min 1/2 |sqrt(W) (r + M dU)|^2 + lm/2 |dU|^2   s.t.  u_min - U <= dU <= u_max - U
(lm: the listing's LEVENBERG_MARQUARDT, 1e-10), then X, U += the step. 'rti' does one iteration per tick from the
previous solution (the shooting nodes keep their gaps: the next iteration closes them); 'sqp' iterates until the
step is below tol. The targets of the reference (angles and thrust that give the reference acceleration against
drag and d) are computed exactly on the nonlinear model (reference_targets).
"""
import math
import time
from dataclasses import dataclass

import numpy as np
import proxsuite

from dob_control_ros.models.multirotor import nonlinear_position_model

NX, NU, NH, NHN = 9, 3, 11, 6


@dataclass(frozen=True)
class NonlinearMpcResult:
    """u0 (phi_ref, theta_ref, T) [rad, rad, m/s^2]; plan_x (N+1, 9), plan_u (N, 3); iterations (SQP), status."""
    u0: np.ndarray
    plan_x: np.ndarray
    plan_u: np.ndarray
    solve_time_s: float
    iterations: int
    status: str
    success: bool


def reference_targets(model, v_r, a_r, d, yaw):
    """(phi, theta, T) per reference sample (M, 3 arrays) that give a_r at v_r against drag and d at `yaw`, on the
    nonlinear model: z_axis T = a_r + drag v_r - d + g e_z."""
    need = np.atleast_2d(a_r) + np.asarray(model.drag) * np.atleast_2d(v_r) - np.asarray(d, float) + [0.0, 0.0, model.g]
    T = np.linalg.norm(need, axis=1)
    z = need / T[:, None]
    c, s = math.cos(yaw), math.sin(yaw)
    zx, zy = c * z[:, 0] + s * z[:, 1], -s * z[:, 0] + c * z[:, 1]       # Rz(-yaw) z = [s_theta c_phi, -s_phi, ...]
    phi = -np.arcsin(np.clip(zy, -1.0, 1.0))
    theta = np.arctan2(zx, z[:, 2])
    return phi, theta, T


class NonlinearMpc:
    def __init__(self, model, dt=0.1, horizon=20, q=(300, 300, 500, 10, 10, 30, 20, 20), r=(50, 50, 1),
                 q_terminal=None, tilt_max=math.radians(45), thrust_min=None, thrust_max=None, mode='rti',
                 max_iterations=10, tol=1e-6, integrator_steps=2):
        import casadi as ca
        if mode not in ('rti', 'sqp'):
            raise ValueError(f"mode must be 'rti' or 'sqp', got {mode!r}")
        if int(horizon) < 1 or not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'horizon >= 1 and dt > 0 required, got {horizon}, {dt}')
        q, r = np.asarray(q, float), np.asarray(r, float)
        if q.shape != (8,) or r.shape != (3,) or np.any(q < 0) or np.any(r <= 0):
            raise ValueError('weights: q 8 values >= 0 (p, v, roll, pitch), r 3 values > 0')
        self.model, self.dt, self.N, self.mode = model, float(dt), int(horizon), mode
        self.max_iterations, self.tol = int(max_iterations), float(tol)
        g = model.g
        self.u_min = np.array([-tilt_max, -tilt_max, 0.5 * g if thrust_min is None else thrust_min])
        self.u_max = np.array([tilt_max, tilt_max, 1.5 * g if thrust_max is None else thrust_max])
        if np.any(self.u_min >= self.u_max):
            raise ValueError(f'input bounds: u_min < u_max required, got {self.u_min}, {self.u_max}')
        # Stage weights on h = [p, v, phi, theta, phi_ref, theta_ref, a_z]: q for p, v, phi, theta; r for the
        # references and the vertical acceleration (the listing's W has one weight per entry of h).
        self.w = np.sqrt(np.concatenate([q, r]))
        self.w_n = np.sqrt(q[:6] if q_terminal is None else np.asarray(q_terminal, float))
        f = nonlinear_position_model(model)
        x, u, p = ca.SX.sym('x', NX), ca.SX.sym('u', NU), ca.SX.sym('p', 4)
        h_int = self.dt / int(integrator_steps)
        xk = x
        for _ in range(int(integrator_steps)):
            k1 = f(xk, u, p)
            k2 = f(xk + h_int / 2 * k1, u, p)
            k3 = f(xk + h_int / 2 * k2, u, p)
            k4 = f(xk + h_int * k3, u, p)
            xk = xk + h_int / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        phi, theta = x[6], x[7]
        a_z = ca.cos(theta) * ca.cos(phi) * u[2] - g
        h = ca.vertcat(x[0:6], phi, theta, u[0], u[1], a_z)
        stage = ca.Function('stage', [x, u, p], [xk, ca.jacobian(xk, x), ca.jacobian(xk, u), h, ca.jacobian(h, x),
                                                 ca.jacobian(h, u)])
        self.stage = stage.map(self.N, 'serial')
        self.X = None
        self.U = None
        self.qp = proxsuite.proxqp.dense.QP(self.N * NU, 0, 0, True)
        self.qp.settings.eps_abs = 1e-7
        self.lm = 1e-10

    # ------------------------------------------------------------------ one SQP iteration
    def _iterate(self, x0, p, h_ref, hN_ref):
        N = self.N
        X, U = self.X, self.U
        xn, A, B, h, Hx, Hu = (np.array(v) for v in self.stage(X[:N].T, U.T, np.tile(p, (N, 1)).T))
        # mapped Jacobians come side by side, (rows, N x cols): -> (N, rows, cols)
        A = A.reshape(NX, N, NX).transpose(1, 0, 2)
        B = B.reshape(NX, N, NU).transpose(1, 0, 2)
        Hx = Hx.reshape(NH, N, NX).transpose(1, 0, 2)
        Hu = Hu.reshape(NH, N, NU).transpose(1, 0, 2)
        gaps = xn.T - X[1:]                                   # c_k = F(x_k, u_k) - x_{k+1}
        # condensing: dx_k = e_k + G_k dU
        nU = N * NU
        G = np.zeros((N + 1, NX, nU))
        e = np.zeros((N + 1, NX))
        e[0] = x0 - X[0]
        for k in range(N):
            G[k + 1] = A[k] @ G[k]
            G[k + 1][:, k * NU:(k + 1) * NU] += B[k]
            e[k + 1] = A[k] @ e[k] + gaps[k]
        M = np.zeros((N * NH + NHN, nU))
        r0 = np.zeros(N * NH + NHN)
        for k in range(N):
            rows = slice(k * NH, (k + 1) * NH)
            M[rows] = Hx[k] @ G[k]
            M[rows, k * NU:(k + 1) * NU] += Hu[k]
            r0[rows] = h[:, k] - h_ref[k] + Hx[k] @ e[k]
            M[rows] *= self.w[:, None]
            r0[rows] *= self.w
        last = slice(N * NH, N * NH + NHN)
        M[last] = G[N][:6] * self.w_n[:, None]
        r0[last] = (X[N, :6] + e[N, :6] - hN_ref) * self.w_n
        H = M.T @ M + self.lm * np.eye(nU)
        grad = M.T @ r0
        flat_u = U.reshape(-1)
        self.qp.init(H, grad, None, None, None, None, None, np.tile(self.u_min, N) - flat_u,
                     np.tile(self.u_max, N) - flat_u)
        self.qp.solve()
        status = str(self.qp.results.info.status).split('.')[-1]
        dU = np.array(self.qp.results.x)
        if status != 'PROXQP_SOLVED' or not np.all(np.isfinite(dU)):
            return status, math.inf
        dX = e + G @ dU
        self.X = X + dX
        self.U = U + dU.reshape(N, NU)
        return 'solved', float(np.max(np.abs(dU)))

    # ------------------------------------------------------------------ solve
    def references(self, ref_p, ref_v, ref_a, d, yaw):
        """(h_ref (N, 11), hN_ref (6,), u_ref (N, 3)) from the reference's p, v, a (N+1, 3) and d."""
        m = self.model
        phi, theta, T = reference_targets(m, ref_v, ref_a, d, yaw)
        a_z = np.cos(theta) * np.cos(phi) * T - m.g
        h_ref = np.column_stack([ref_p, ref_v, phi, theta, phi / m.roll_gain, theta / m.pitch_gain, a_z])[:self.N]
        u_ref = np.column_stack([phi / m.roll_gain, theta / m.pitch_gain, T])[:self.N]
        return h_ref, np.concatenate([ref_p[self.N], ref_v[self.N]]), u_ref

    def solve(self, x0, d, ref_p, ref_v, ref_a, yaw_rate, yaw_ref=0.0):
        """x0 (9,), d (3,) [m/s^2], the reference's p, v, a over the horizon (N+1, 3), the yaw rate commanded."""
        t0 = time.perf_counter()
        x0 = np.asarray(x0, dtype=float)
        p = np.concatenate([[yaw_rate], np.asarray(d, float)])
        h_ref, hN_ref, u_ref = self.references(np.asarray(ref_p), np.asarray(ref_v), np.asarray(ref_a), d, yaw_ref)
        if self.X is None or not np.all(np.isfinite(self.X)) or not np.all(np.isfinite(self.U)):
            self.U = np.clip(u_ref, self.u_min, self.u_max)
            self.X = np.tile(x0, (self.N + 1, 1))
        iterations, status, step = 0, 'solved', math.inf
        try:
            for iterations in range(1, (1 if self.mode == 'rti' else self.max_iterations) + 1):
                status, step = self._iterate(x0, p, h_ref, hN_ref)
                if status != 'solved' or step < self.tol:
                    break
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
            status = f'exception: {exc}'
        ok = status == 'solved' and np.all(np.isfinite(self.U))
        if not ok:
            self.X = self.U = None                       # cold start next time
            return NonlinearMpcResult(np.full(3, np.nan), np.full((self.N + 1, NX), np.nan),
                                      np.full((self.N, NU), np.nan), time.perf_counter() - t0, iterations, status, False)
        return NonlinearMpcResult(self.U[0].copy(), self.X.copy(), self.U.copy(), time.perf_counter() - t0, iterations,
                                  status, True)
