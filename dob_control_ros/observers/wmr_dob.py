"""Disturbance observers of the wheeled-robot DRMPC (seed 000, "Case 1" and "Case 2").

Both observe the scalar velocity disturbance d_v of  xi_f' = B1(theta) u_f + B2(theta) d_v.
Pure numpy: no ROS in here.

Shared structure (seed 000, Appendix 1): the auxiliary function
    s(xi) = x cos theta + y sin theta,   ds/dxi = [cos, sin, y cos - x sin]
satisfies ds/dxi . B2(theta) = 1 for every xi, which is what makes the error dynamics
independent of the state. ds/dxi . B1(theta) = [1, y cos - x sin].

Discretisation (seed 000, "DOBs (be careful)"): forward Euler on z, z[k+1] = z[k] + dt z'(k).
The observer is advanced with the *actual* interval between the two state samples it was
given, so a late or missed sample does not silently change the gain.

All three observers share one interface: reset(xi, previous_state=None), estimate(xi),
estimate_state(xi) (what reset() takes to continue without a jump), advance(xi, u, dt, xi_next).

Use per control tick k:   observer.advance(xi[k-1], u[k-1], dt, xi[k])   (if k > 0)
                          d_hat = observer.estimate(xi[k])
The order is the seed's loop (estimate, solve, apply, update) with the update moved to the
start of the next tick, where the true dt is known; the arithmetic is the same.
"""
import math

import numpy as np

from dob_control_ros.models.linear import single_output_observer_gain


def _s_and_grad(xi):
    x, y, th = xi
    c, s = np.cos(th), np.sin(th)
    return x * c + y * s, np.array([c, s, y * c - x * s])


def _substeps(xi, u, dt, sample_time, xi_next=None):
    """(h, s(xi_j), ds/dxi(xi_j) . B1 u) for the Euler steps of one advance over dt.

    A normal tick (dt <= sample_time) is one step at xi: the seed's discretisation. A longer
    interval (a late odometry sample after a stall) is split into equal steps no longer than
    sample_time, because the stability bounds (0 < L1 < 2/delta, spectral radius of
    I + delta (W - L2 C) < 1) hold only for such steps; the state of each step is interpolated
    between xi and xi_next (when given), so the observer follows the path as the continuous one
    does. Holding xi instead would add the whole jump L (s(xi_next) - s(xi)) at once, after z has
    already relaxed: an estimate error of order L dt.
    """
    xi = np.asarray(xi, dtype=float)
    n = 1 if dt <= sample_time * (1.0 + 1e-9) else math.ceil(dt / sample_time)
    if n == 1 or xi_next is None:
        s, grad = _s_and_grad(xi)
        return [(dt / n, s, _grad_dot_b1u(grad, u))] * n
    step = np.asarray(xi_next, dtype=float) - xi
    step[2] = np.pi - np.mod(np.pi - step[2], 2.0 * np.pi)   # shortest heading change
    out = []
    for j in range(n):
        s, grad = _s_and_grad(xi + (j / n) * step)
        out.append((dt / n, s, _grad_dot_b1u(grad, u)))
    return out


def _grad_dot_b1u(grad, u):
    # ds/dxi . B1(theta) u = u_v + (y cos - x sin) u_w   (derived above; rho cancels)
    return u[0] + grad[2] * u[1]


class UnknownDisturbanceObserver:
    """DOB1: no information on d_v. q1 = L1 s(xi), l1 = dq1/dxi (seed 000, Case 1).

    Continuous error dynamics e' = d_v' - L1 e (Appendix 1); the Euler discretisation gives
    e[k+1] = (1 - dt L1) e[k] + ..., stable only for 0 < L1 < 2/dt (seed 000, "Some Risks").
    """

    def __init__(self, gain, sample_time):
        gain = float(gain)
        if not (sample_time > 0.0):
            raise ValueError(f'sample_time must be > 0, got {sample_time}')
        upper = 2.0 / sample_time
        if not (0.0 < gain < upper):
            raise ValueError(f'dob1 gain L1 must satisfy 0 < L1 < 2/delta = {upper:g}, got {gain:g}')
        self.gain = gain
        self.sample_time = float(sample_time)
        self.z = 0.0

    @property
    def discrete_pole(self):
        return 1.0 - self.sample_time * self.gain

    def reset(self, xi, d_hat0=None):
        """Start so that estimate(xi) == d_hat0 (0 if None)."""
        s, _ = _s_and_grad(np.asarray(xi, dtype=float))
        self.z = (0.0 if d_hat0 is None else float(d_hat0)) - self.gain * s

    def estimate(self, xi):
        s, _ = _s_and_grad(xi)
        return self.z + self.gain * s

    # The estimated disturbance state, what reset() takes to continue from (here: d_hat itself).
    estimate_state = estimate

    def advance(self, xi, u, dt, xi_next=None):
        """z <- z + dt z'(xi, u), with z1' = -l1 (B2 (q1 + z1) + B1 u); see _substeps."""
        for h, s, b1u in _substeps(xi, u, dt, self.sample_time, xi_next):
            self.z += h * (-self.gain * (self.z + self.gain * s + b1u))

    def state(self):
        return np.array([self.z])


def harmonic_exosystem(frequencies):
    """W = diag(W_i), W_i = [[0, c_i], [-c_i, 0]], C = [1, 0, 1, 0, ...] (seed 000, Case 2)."""
    freqs = np.asarray(frequencies, dtype=float).ravel()
    if freqs.size == 0 or np.any(freqs <= 0.0) or not np.all(np.isfinite(freqs)):
        raise ValueError(f'harmonic frequencies must be finite and > 0, got {list(freqs)}')
    if len(set(np.round(freqs, 12))) != freqs.size:
        raise ValueError(f'harmonic frequencies must be distinct, got {list(freqs)}')
    m = freqs.size
    W = np.zeros((2 * m, 2 * m))
    C = np.zeros((1, 2 * m))
    for i, c in enumerate(freqs):
        W[2 * i, 2 * i + 1] = c
        W[2 * i + 1, 2 * i] = -c
        C[0, 2 * i] = 1.0
    return W, C


class HarmonicDisturbanceObserver:
    """DOB2: d_v = C d, d' = W d with known frequencies (seed 000, Case 2 and Appendix 2).

    q2 = L2 s(xi), l2 = L2 ds/dxi, so l2 B2 = L2 and the estimation error obeys
    e_d' = (W - L2 C) e_d (the seed's "W - L2" drops the C). With Euler steps of length dt
    the error matrix is A_e = I + dt (W - L2 C) (the seed's "I + (W - L2)" drops the dt);
    the gain is accepted only if the spectral radius of A_e is < 1.

    The gain is either given directly (``gain``) or placed (``poles``: the continuous-time
    eigenvalues wanted for W - L2 C, negative reals, distinct).
    """

    def __init__(self, frequencies, sample_time, poles=None, gain=None):
        if not (sample_time > 0.0):
            raise ValueError(f'sample_time must be > 0, got {sample_time}')
        self.W, self.C = harmonic_exosystem(frequencies)
        n = self.W.shape[0]
        if (poles is None) == (gain is None):
            raise ValueError('give exactly one of dob2 poles or dob2 gain')
        if gain is None:
            poles = np.asarray(poles, dtype=float).ravel()
            if poles.size != n:
                raise ValueError(f'dob2 poles: need {n} values (2 per frequency), got {poles.size}')
            if np.any(poles >= 0.0) or len(set(np.round(poles, 9))) != n:
                raise ValueError(f'dob2 poles must be distinct and < 0, got {list(poles)}')
            # eig(W - L C) = poles; one output, so the gain is unique (Ackermann's formula, no scipy.signal)
            L = single_output_observer_gain(self.W, self.C, poles)
        else:
            L = np.asarray(gain, dtype=float).reshape(n, 1)
        self.L = L.ravel()
        self.sample_time = float(sample_time)
        self.error_matrix = np.eye(n) + self.sample_time * (self.W - np.outer(self.L, self.C))
        self.spectral_radius = float(np.max(np.abs(np.linalg.eigvals(self.error_matrix))))
        if not self.spectral_radius < 1.0:
            raise ValueError(
                f'dob2 gain gives discrete error spectral radius {self.spectral_radius:.4f} >= 1 '
                f'at delta = {sample_time:g}: the observer would diverge; choose slower poles')
        self.z = np.zeros(n)

    def reset(self, xi, d0=None):
        s, _ = _s_and_grad(np.asarray(xi, dtype=float))
        d0 = np.zeros_like(self.z) if d0 is None else np.asarray(d0, dtype=float)
        self.z = d0 - self.L * s

    def estimate_state(self, xi):
        s, _ = _s_and_grad(xi)
        return self.z + self.L * s

    def estimate(self, xi):
        return float(self.C[0] @ self.estimate_state(xi))

    def advance(self, xi, u, dt, xi_next=None):
        """z2' = (W - L2 C) z2 + W q2 - L2 (C q2 + ds/dxi B1 u)   (seed 000, Case 2); see _substeps."""
        for h, s, b1u in _substeps(xi, u, dt, self.sample_time, xi_next):
            d_hat = self.z + self.L * s
            self.z = self.z + h * (self.W @ d_hat - self.L * (self.C[0] @ d_hat + b1u))

    def state(self):
        return self.z.copy()


class NoDisturbanceObserver:
    """The 'no DOB' baseline: always estimates zero."""

    def reset(self, xi, *args):
        pass

    def estimate(self, xi):
        return 0.0

    def estimate_state(self, xi):
        return None

    def advance(self, xi, u, dt, xi_next=None):
        pass

    def state(self):
        return np.zeros(0)


OBSERVER_KINDS = ('none', 'dob1', 'dob2')


def make_wmr_observer(kind, sample_time, dob1_gain=10.0, dob2_frequencies=(1.0, 2.0),
                      dob2_poles=(-2.0, -2.5, -3.0, -3.5)):
    """Build the observer a scenario names; the controller node and the offline replay both call this."""
    if kind == 'none':
        return NoDisturbanceObserver()
    if kind == 'dob1':
        return UnknownDisturbanceObserver(dob1_gain, sample_time)
    if kind == 'dob2':
        return HarmonicDisturbanceObserver(dob2_frequencies, sample_time, poles=dob2_poles)
    raise ValueError(f"observer type must be one of {OBSERVER_KINDS}, got '{kind}'")
