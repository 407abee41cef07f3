"""The flexible arm's loop objects (seed 004): the step contract the nodes and the offline re-runs share (no ROS).

* ``PlantLoop``: the plant's period (the plant node's physics, and the in-process closed loop of the sweeps):
  the sample of time t_k (measured angles with noise, the torques applied over the period before, the true
  state and load), then ``advance`` over [t_k, t_k+1) with the answer held.
* ``measurement_sample`` / ``state_sample`` / ``estimate_sample``: a sensor_msgs/JointState (duck-typed) of
  /flex/joint_states, /flex/state, /flex/observer/estimate -> its numbers, or why not (size, names, nan).
* ``ObserverLoop``: the offset-free observer (observers/offset_free.py) stepped once per measurement: predict
  with the torques the plant says it applied over the period that ended at this sample, correct with the
  measured joint angles.
* ``ControllerLoop``: one controller tick for the state-feedback baseline, the state MPC or the output MPC
  (target selection with d_hat, then the MPC on x_hat), with the safety chain: target selection failed -> the
  previous target; MPC failed (infeasible, not converged, non-finite) -> the baseline state feedback on the
  same state, saturated; no usable input -> the baseline on the last usable state (zero torque before any).

Units: stamps in integer ns of the plant's simulated clock, angles in rad, torques in N m.
"""
import math
from dataclasses import dataclass

import numpy as np

from dob_control_ros.models.flexible_arm import IS1D, IS2D
from dob_control_ros.systems.flexible_arm import interface as iface

FALLBACKS = ('none', 'previous_target', 'lqr', 'last_state_lqr', 'zero')


@dataclass(frozen=True)
class PlantSample:
    k: int
    stamp_ns: int
    y: np.ndarray            # measured [s1, s2] (NaN for an injected fault)
    u_applied: np.ndarray    # [T1, T2] over the period that ended here
    x: np.ndarray            # the true state (NaN for an injected fault)
    load: np.ndarray         # the true link load torques acting now


class PlantLoop:
    """The simulated arm's periods (models/flexible_arm.LinearPlant in exact substeps), the joint angles measured
    through ``sensor`` (models/sensors.SensorSpec: the seed's white noise, and an encoder's counts and a delay in
    samples if given; None: ideal), the load from load_start_s, actuator clipping and NaN samples for fault
    injection."""

    def __init__(self, arm, control_period, substep_s, x0, torque_limit, load, load_start_s=0.0, sensor=None,
                 nan_samples=()):
        from dob_control_ros.models.flexible_arm import LinearPlant
        from dob_control_ros.models.sensors import SampledSensor, SensorSpec
        ratio = control_period / substep_s
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(f'control_period {control_period} s must be a whole multiple of substep_s {substep_s} s')
        self.substeps = int(round(ratio))
        self.period = float(control_period)
        self.period_ns = int(round(control_period * 1e9))
        self.plant = LinearPlant(arm, substep_s, x0)
        self.limit = np.asarray(torque_limit, dtype=float)
        self.load, self.load_start_s = np.asarray(load, dtype=float), float(load_start_s)
        self.sensor = SampledSensor(sensor or SensorSpec(), 2, control_period)
        self.sigma = float(self.sensor.noise_std.max())
        self.nan_samples = {int(k) for k in nan_samples if k >= 0}
        self.k = 0
        self.u_applied = np.zeros(2)

    def load_at(self, k):
        return self.load if k * self.period >= self.load_start_s - 1e-12 else np.zeros(2)

    def load_now(self):
        return self.load_at(self.k)

    def propagate(self, x, k, tau):
        """The states at the substeps of period k from x with tau (clipped at the actuator limit) and the load as
        applied then: what advance() steps through, and what the offline checks look at between the samples."""
        u = np.clip(np.asarray(tau, dtype=float), -self.limit, self.limit)
        load = self.load_at(k)
        p = self.plant
        out = np.empty((self.substeps, len(x)))
        for i in range(self.substeps):
            x = p.Ad @ x + p.Bd @ u + p.Bld @ load
            out[i] = x
        return out

    def sample(self):
        """The sample of the current time (call once per period: it draws the noise and moves the delay line)."""
        x = self.plant.x.copy()
        y, _ = self.sensor.measure(x[[2, 6]], x[[3, 7]])
        if self.k in self.nan_samples:
            y, x = np.full(2, math.nan), np.full(8, math.nan)
        return PlantSample(self.k, self.k * self.period_ns, y, self.u_applied.copy(), x, self.load_now().copy())

    def advance(self, tau):
        """Apply tau (clipped at the actuator limit) over the period; returns whether it was clipped."""
        tau = np.asarray(tau, dtype=float)
        clipped = bool(np.any(np.abs(tau) > self.limit))
        self.plant.x = self.propagate(self.plant.x, self.k, tau)[-1].copy()
        self.u_applied = np.clip(tau, -self.limit, self.limit)
        self.k += 1
        return clipped


def _stamp_ns(stamp):
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _vector(values, n, names, expected):
    if len(values) != n:
        return 'size', None
    if names and tuple(names) != tuple(expected):
        return 'names', None
    v = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(v)):
        return 'nan', None
    return None, v


@dataclass(frozen=True)
class Measurement:
    """y: measured [s1, s2] (None if unusable, with why), u_applied: [T1, T2] over the period before."""
    stamp_ns: int
    y: object
    u_applied: object
    why: object = None


def measurement_sample(msg):
    """Measurement of a /flex/joint_states message (why set when the angles are unusable; u_applied None when
    the efforts are)."""
    why, y = _vector(msg.position, 2, msg.name, iface.JOINT_NAMES)
    why_u, u = _vector(msg.effort, 2, (), ())
    return Measurement(_stamp_ns(msg.header.stamp), y, u, why or (None if why_u is None else f'effort_{why_u}'))


def state_sample(msg):
    """(why, stamp_ns, x) of a /flex/state message."""
    why, x = _vector(msg.position, 8, msg.name, iface.STATE_NAMES)
    return why, _stamp_ns(msg.header.stamp), x


def estimate_sample(msg, n_z):
    """(why, stamp_ns, z) of a /flex/observer/estimate message with n_z entries ([x_hat; d_hat])."""
    names = iface.ESTIMATE_NAMES[:n_z] if n_z <= 8 else iface.ESTIMATE_NAMES
    why, z = _vector(msg.position, n_z, msg.name, names)
    return why, _stamp_ns(msg.header.stamp), z


# --------------------------------------------------------------------------- observer
@dataclass(frozen=True)
class EstimateResult:
    stamp_ns: int
    z: np.ndarray          # [x_hat; d_hat] (NaN when 'lost')
    event: str             # 'reset' | 'update' | 'predicted' | 'lost'


class ObserverLoop:
    def __init__(self, observer):
        self.observer = observer
        self.n_z = observer.n + observer.n_d
        self.started = False

    def step(self, m: Measurement):
        obs = self.observer
        if not self.started:
            if m.y is None:
                return EstimateResult(m.stamp_ns, np.full(self.n_z, np.nan), 'lost')
            obs.z, obs.z_pred = None, None
            self.started = True
            return EstimateResult(m.stamp_ns, obs.update(m.y), 'reset')
        if m.u_applied is None:
            # the input of the last period is unknown: the estimate cannot be propagated; start again
            self.started = False
            return EstimateResult(m.stamp_ns, np.full(self.n_z, np.nan), 'lost')
        z_pred = obs.predict(m.u_applied)
        if m.y is None:
            obs.z, obs.z_pred = z_pred, None          # coast on the model over a bad measurement
            return EstimateResult(m.stamp_ns, z_pred.copy(), 'predicted')
        return EstimateResult(m.stamp_ns, obs.update(m.y), 'update')


# --------------------------------------------------------------------------- controller
@dataclass(frozen=True)
class TickResult:
    command: np.ndarray
    fallback: str
    status: str
    solve_time_s: float
    target_time_s: float
    iterations: int
    cost: float
    x_r: np.ndarray
    u_r: np.ndarray
    target_status: str
    target_error: float
    d: np.ndarray
    y_r: np.ndarray          # the set point of this tick


class ControllerLoop:
    """``reference``: None holds y_r; a received trajectory of [s1, s2] (models/references.SampledTrajectory: a
    call t -> (positions, velocities, accelerations), at_times for the preview's horizon) gives the set point y_r(t)
    of each tick, t from the first tick's stamp. The seed's MPC regulates to a steady state: it follows a moving y_r through target selection
    (eq. 21) at every sample, lagging it by its closed loop. With ``preview_period_s`` (mpc.preview; the MPCs only)
    it tracks: the stage targets of the MPC's preview (TerminalSetMpc) are, at the horizon's samples t + k period,
    k = 0..N, the steady state of y_r there (TargetSelector.solve_many, the same d) with the joint rates s1', s2'
    set to the reference's y_r' there (a steady state has them zero, and the cost would hold the arm back from the
    motion it is asked for). The last one too, which the terminal cost and set are about: while y_r moves no
    terminal set is invariant anyway (the next tick's targets differ), and with zero rates there the terminal cost
    holds the arm back (a ramp on the model plant: RMS 0.0144 rad against 0.0026, test_flexible_arm_mpc); once y_r
    holds, y_r' = 0 and every target is its steady state, about which the set is invariant. A later sample whose
    target fails holds the one before. The status's x_r, u_r and the LQR fallback are the tick's steady-state
    target (zero joint rates)."""

    def __init__(self, kind, mpc, selector, y_r, reference=None, preview_period_s=None):
        if preview_period_s is not None and kind == 'state_feedback':
            raise ValueError('a preview needs an MPC (controller.type state_mpc or output_mpc)')
        self.preview_period_s = preview_period_s
        self.kind, self.mpc, self.selector = kind, mpc, selector
        self.y_r = np.asarray(y_r, dtype=float)
        x_r, u_r, _, _, _ = selector.solve(self.y_r, np.zeros(selector.B_d.shape[1]))
        self.nominal_target = (x_r, u_r)
        self.target = (x_r, u_r)
        self.target_for = self.y_r.copy()       # the state controllers' target: selected for this set point, d = 0
        self.reference, self.t0_ns = reference, None
        self.last_x = None
        self.counts = {k: 0 for k in FALLBACKS}

    def set_point(self, stamp_ns):
        """y_r of the tick at ``stamp_ns``."""
        if self.reference is None:
            return self.y_r
        if self.t0_ns is None:
            self.t0_ns = int(stamp_ns)
        return np.asarray(self.reference((int(stamp_ns) - self.t0_ns) * 1e-9)[0], dtype=float)

    def preview(self, stamp_ns, d_full):
        """(X_r, U_r, W) of the horizon's samples (the tick's own target first) for TerminalSetMpc.solve, or None
        without a preview."""
        if self.preview_period_s is None or self.reference is None:
            return None
        ts = (int(stamp_ns) - self.t0_ns) * 1e-9 + self.preview_period_s * np.arange(self.mpc.N + 1)
        Y, Yd, _ = self.reference.at_times(ts)
        X_r, U_r, solved = self.selector.solve_many(Y, d_full)
        X_r[0], U_r[0] = self.target
        for k in range(1, X_r.shape[0]):
            if not solved[k]:
                X_r[k], U_r[k], Yd[k] = X_r[k - 1], U_r[k - 1], Yd[k - 1]
        X_r[:, [IS1D, IS2D]] = Yd
        return X_r, U_r, self.mpc.target_drift(X_r, U_r, self.selector.B_d @ d_full)

    def tick(self, value, stamp_ns=0):
        """One tick on a usable input: the true state x (8) for the state controllers, [x_hat; d_hat] for the
        output MPC; ``stamp_ns`` times a topic reference."""
        value = np.asarray(value, dtype=float)
        x = value[:8]
        d = value[8:] if self.kind == 'output_mpc' else np.zeros(0)
        d_full = np.zeros(self.selector.B_d.shape[1])
        d_full[:d.size] = d
        y_r = self.set_point(stamp_ns)
        fallback, t_status, t_err, t_time = 'none', 'nominal', 0.0, 0.0
        if self.kind == 'output_mpc' or not np.array_equal(y_r, self.target_for):
            x_r, u_r, t_status, t_time, t_err = self.selector.solve(y_r, d_full)
            if t_status == 'solved':
                self.target = (x_r, u_r)
                self.target_for = y_r.copy()
            else:
                fallback = 'previous_target'
        x_r, u_r = self.target
        self.last_x = x.copy()
        if self.kind == 'state_feedback':
            u = self.mpc.lqr_input(x, x_r, u_r)
            res = None
        else:
            res = self.mpc.solve(x, x_r, u_r, self.preview(stamp_ns, d_full))
            if res.success:
                u = self.mpc.saturate(res.u0)   # the QP's tolerance (1e-9 N m over, measured)
            else:
                u = self.mpc.lqr_input(x, x_r, u_r)
                fallback = 'lqr'
        self.counts[fallback] += 1
        return TickResult(np.asarray(u, dtype=float), fallback, 'state_feedback' if res is None else res.status,
                          0.0 if res is None else res.solve_time_s, t_time, 0 if res is None else res.iterations,
                          math.nan if res is None else res.cost, x_r.copy(), u_r.copy(), t_status, float(t_err), d_full,
                          y_r.copy())

    def safe(self):
        """No usable input this tick: the baseline on the last usable state around the current target
        (saturated), or zero torque before the first."""
        x_r, u_r = self.target
        if self.last_x is None:
            self.counts['zero'] += 1
            return np.zeros(2), 'zero'
        self.counts['last_state_lqr'] += 1
        return self.mpc.lqr_input(self.last_x, x_r, u_r), 'last_state_lqr'
