"""The multirotor's augmented-state disturbance observer for offset-free MPC (seed 002, slide "Linear MPC":
the dynamics augmented with F_ext, output feedback with gains L_x, L_F). Pure numpy/scipy.

Model (models/multirotor.linear_position_model, zero-order hold at the observer's period dt):
    x_{k+1} = A x_k + B u_k + B_d d_k,   d_{k+1} = d_k,   y_k = C x_k
with x = [p, v, I_phi, I_theta], u = [I_phi_ref, I_theta_ref, T] (T: thrust deviation from hover, m/s^2),
d = F_ext / m [m/s^2] (so a mass or thrust-coefficient error also shows up in d), y the odometry's p, v and the
inertial-frame roll/pitch (C = I: every state is measured).

The seed writes the update as  z_{k+1} = A_a z_k + B_a u_k + L (C z_k - y_k)  (predicted minus measured), which
needs L to be negative definite in the measured directions; we use the usual form with the innovation
y - C z and L = A_a K, K the steady-state Kalman gain of the augmented system (scipy's DARE on the dual), so
L_seed = -L. Gains are computed from the noise covariances, never typed. Three bugs of the public anchor are
avoided and tested (test_multirotor_observer.py): the innovation sign, the sign of the drag in the prediction
(the drag decelerates: -k_D v), and yaw wrap-around (the inertial-frame angles come from cos/sin of yaw, so a
yaw crossing +-pi does not jump).
"""
import numpy as np

from dob_control_ros.models.multirotor import discretise, linear_position_model
from dob_control_ros.observers.offset_free import augmented_model, steady_state_kalman_gain


def augmented(A, B, Bd):
    """(A_a, B_a, C_a) of z = [x; d] with the disturbance as a random walk and y = x."""
    n, k = A.shape[0], Bd.shape[1]
    return augmented_model(A, B, np.eye(n), Bd, np.zeros((n, k)))


class AugmentedStateObserver:
    """One-step predictor of [x; d] at a fixed period. Covariances (diagonals): process noise per state
    (q_x, 8 values) and per disturbance axis (q_d, 3 values: how fast d may drift, (m/s^2)^2 per step), and
    measurement noise (r, 8 values). The estimate of sample k is the filtered one (a-posteriori), the
    prediction to k+1 uses the input applied over [k, k+1)."""

    def __init__(self, attitude_model, dt, q_x, q_d, r, d_bound=np.inf):
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f'observer period must be > 0, got {dt}')
        A, B, Bd = discretise(*linear_position_model(attitude_model), dt)
        self.A, self.B, self.Bd = A, B, Bd
        self.A_a, self.B_a, self.C_a = augmented(A, B, Bd)
        q_x, q_d, r = (np.asarray(v, dtype=float) for v in (q_x, q_d, r))
        if q_x.shape != (8,) or q_d.shape != (3,) or r.shape != (8,):
            raise ValueError(f'covariances: q_x 8, q_d 3, r 8 values; got {q_x.size}, {q_d.size}, {r.size}')
        if np.any(q_x < 0) or np.any(q_d <= 0) or np.any(r <= 0) or not np.all(np.isfinite(np.r_[q_x, q_d, r])):
            raise ValueError('covariances must be finite, q_x >= 0, q_d > 0, r > 0')
        self.dt = float(dt)
        self.K = steady_state_kalman_gain(self.A_a, self.C_a, np.diag(np.r_[q_x, q_d]), np.diag(r))
        self.L = self.A_a @ self.K                      # predictor gain (innovation y - C z); seed's L = -this
        self.d_bound = np.broadcast_to(np.asarray(d_bound, dtype=float), (3,)).copy()
        self.z_pred = None                             # a-priori [x; d] of the next sample
        self.z = None                                  # a-posteriori of the last sample

    @property
    def L_x(self):
        return self.L[:8]

    @property
    def L_F(self):
        return self.L[8:]

    def error_dynamics_eigenvalues(self):
        """Eigenvalues of the predictor's error dynamics A_a - L C_a (inside the unit circle: stable)."""
        return np.linalg.eigvals(self.A_a - self.L @ self.C_a)

    def reset(self, y, d0=None):
        self.z = np.concatenate([np.asarray(y, dtype=float), np.zeros(3) if d0 is None else np.asarray(d0, float)])
        self.z_pred = None

    def update(self, y):
        """Correct with the measurement y of this sample; returns the a-posteriori [x; d]."""
        y = np.asarray(y, dtype=float)
        if self.z_pred is None:
            if self.z is None:
                self.reset(y)
                return self.z.copy()
            self.z_pred = self.z.copy()
        innovation = y - self.C_a @ self.z_pred
        z = self.z_pred + self.K @ innovation
        z[8:] = np.clip(z[8:], -self.d_bound, self.d_bound)
        self.z = z
        self.z_pred = None
        return z.copy()

    def predict(self, u, steps=1):
        """Propagate the a-posteriori estimate over `steps` periods with the input u held."""
        if self.z is None:
            raise RuntimeError('predict before the first update')
        z = self.z
        for _ in range(max(1, int(steps))):
            z = self.A_a @ z + self.B_a @ np.asarray(u, dtype=float)
        self.z_pred = z
        return z.copy()

    @property
    def d_hat(self):
        return None if self.z is None else self.z[8:].copy()
