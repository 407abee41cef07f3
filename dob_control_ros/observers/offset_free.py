"""Augmented-state (offset-free) observer for a linear plant with constant disturbances (seed 004, eqs. 16-20;
the multirotor's observer of seed 002 uses the same augmentation with C = I). Pure numpy/scipy.

    x_{k+1} = A x_k + B u_k + B_d d_k,   d_{k+1} = d_k,   y_k = C x_k + C_d d_k + v_k

The estimate of sample k is the filtered one (a-posteriori, using y_k), z = [x; d]; the prediction to k + 1
uses the input applied over [k, k+1). The seed writes the one-step predictor (eq. 20) with gain [K_1; K_2];
that predictor's gain is L = A_a K_f for our filter gain K_f, and both have the error dynamics A_a - L C_a.

Detectability of the augmentation (the seed's eq. 19 prints -B where the disturbance matrix belongs):
    rank [[I - A, -B_d], [C, C_d]] = n + n_d
is checked when the observer is built (``rank_condition``); an output disturbance (B_d = 0, C_d = I) on a plant
with integrators fails it, which is why seed 004 uses a load (input-side) disturbance.

Gains: the steady-state Kalman filter of the augmented system (process noise per state and per disturbance,
measurement noise per output), or pole placement of A_a - L C_a at given radii (the seed's "much faster poles";
its Fig. 11 trade-off is a sweep over the radius).
"""
import warnings

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import place_poles


def augmented_model(A, B, C, B_d, C_d):
    """(A_a, B_a, C_a) of z = [x; d], d a random walk."""
    n, k = A.shape[0], B_d.shape[1]
    A_a = np.block([[A, B_d], [np.zeros((k, n)), np.eye(k)]])
    B_a = np.vstack([B, np.zeros((k, B.shape[1]))])
    C_a = np.hstack([C, C_d])
    return A_a, B_a, C_a


def steady_state_kalman_gain(A_a, C_a, Q, R):
    """K = P C^T (C P C^T + R)^-1 with P the a-priori steady-state covariance (DARE of the dual system)."""
    P = solve_discrete_are(A_a.T, C_a.T, Q, R)
    return P @ C_a.T @ np.linalg.inv(C_a @ P @ C_a.T + R)


def rank_condition(A, C, B_d, C_d):
    """(rank, n + n_d) of [[I - A, -B_d], [C, C_d]] (seed eq. 19, with B_d for its misprinted B)."""
    n, k = A.shape[0], B_d.shape[1]
    M = np.block([[np.eye(n) - A, -B_d], [C, C_d]])
    return int(np.linalg.matrix_rank(M)), n + k


def placed_poles(radius, count, spread=0.05):
    """count distinct real poles from radius down to radius (1 - spread) (place_poles needs each pole at most
    rank(C) times)."""
    if not (0.0 <= radius < 1.0):
        raise ValueError(f'observer pole radius must be in [0, 1), got {radius}')
    return radius * np.linspace(1.0, 1.0 - spread, count)


class OffsetFreeObserver:
    def __init__(self, A, B, C, B_d, C_d, q_x=None, q_d=None, r=None, pole_radius=None):
        self.A, self.B, self.C, self.B_d, self.C_d = (np.asarray(a, dtype=float) for a in (A, B, C, B_d, C_d))
        n, k, p = self.A.shape[0], self.B_d.shape[1], self.C.shape[0]
        self.n, self.n_d = n, k
        rank, need = rank_condition(self.A, self.C, self.B_d, self.C_d)
        if rank != need:
            raise ValueError(f'augmented system not detectable: rank [[I - A, -B_d], [C, C_d]] = {rank} < {need} '
                             '(seed eq. 19); choose another disturbance model')
        self.A_a, self.B_a, self.C_a = augmented_model(self.A, self.B, self.C, self.B_d, self.C_d)
        if pole_radius is not None:
            poles = placed_poles(float(pole_radius), n + k)
            with warnings.catch_warnings():
                # YT's robustness iteration may stop early ("convergence was not reached"); the poles are
                # placed all the same, which is checked below
                warnings.simplefilter('ignore', UserWarning)
                L = place_poles(self.A_a.T, self.C_a.T, poles).gain_matrix.T
            got = np.sort_complex(np.linalg.eigvals(self.A_a - L @ self.C_a))
            # 1e-3: the placement of ten close poles through two outputs is ill-conditioned (radius 0.3: 1e-4 off)
            if np.max(np.abs(got - np.sort_complex(poles.astype(complex)))) > 1e-3 or np.max(np.abs(got)) >= 1.0:
                raise ValueError(f'pole placement at radius {pole_radius:g} failed (got |poles| up to '
                                 f'{np.max(np.abs(got)):.4g})')
            self.L = L
            self.K = np.linalg.solve(self.A_a, L)
            self.design = f'poles at radius {float(pole_radius):g}'
        else:
            q_x, q_d, r = (np.asarray(v, dtype=float) for v in (q_x, q_d, r))
            if q_x.shape != (n,) or q_d.shape != (k,) or r.shape != (p,):
                raise ValueError(f'covariances: q_x {n}, q_d {k}, r {p} values; got {q_x.size}, {q_d.size}, {r.size}')
            if (np.any(q_x < 0) or np.any(q_d <= 0) or np.any(r <= 0)
                    or not np.all(np.isfinite(np.concatenate([q_x, q_d, r])))):
                raise ValueError('covariances must be finite, q_x >= 0, q_d > 0, r > 0')
            self.K = steady_state_kalman_gain(self.A_a, self.C_a, np.diag(np.concatenate([q_x, q_d])), np.diag(r))
            self.L = self.A_a @ self.K
            self.design = 'steady-state Kalman'
        self.z = None            # a-posteriori [x; d] of the last sample
        self.z_pred = None       # a-priori [x; d] of the next sample

    def error_dynamics_eigenvalues(self):
        return np.linalg.eigvals(self.A_a - self.L @ self.C_a)

    def reset(self, z0):
        self.z = np.asarray(z0, dtype=float).copy()
        self.z_pred = None

    def update(self, y):
        """Correct with the measurement of this sample; returns the a-posteriori [x; d]. The first sample starts
        from z = 0 predicted (the seed's x_hat(0) = 0) unless reset() gave a start."""
        y = np.asarray(y, dtype=float)
        if self.z_pred is None:
            self.z_pred = np.zeros(self.n + self.n_d) if self.z is None else self.z.copy()
        self.z = self.z_pred + self.K @ (y - self.C_a @ self.z_pred)
        self.z_pred = None
        return self.z.copy()

    def predict(self, u):
        """Propagate the a-posteriori estimate over one period with the input u held."""
        if self.z is None:
            raise RuntimeError('predict before the first update')
        self.z_pred = self.A_a @ self.z + self.B_a @ np.asarray(u, dtype=float)
        return self.z_pred.copy()

    @property
    def x_hat(self):
        return None if self.z is None else self.z[:self.n].copy()

    @property
    def d_hat(self):
        return None if self.z is None else self.z[self.n:].copy()
