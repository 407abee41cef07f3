"""The Euler-Lagrange robots' loop objects: the step contract the nodes and the offline re-runs share (no ROS).
One frozen sample per state sample a node acts on, one frozen result per step.

* ElObserverLoop: the CTC's observer (the CTC node, el_observer, the CTC re-run). The per-sample logic (restart
  after a gap or a failure, hold on a repeated sample, advance with the torque applied over the interval) is
  written here once; observers/el_dob.py does the algebra.
* TeleopSideLoop, TeleopObserverLoop: one teleoperation side, and its NDOB alone (teleop_controller,
  teleop_observer, teleop_replay.py), with teleop_sample() reading a sample's messages and LockstepPairing
  choosing which sample to step; controllers/teleop.py does the algebra.

Units: stamps in integer nanoseconds of the plant's clock; q [rad], q' [rad/s]; torques [N m]."""
from dataclasses import dataclass

import numpy as np

from dob_control_ros.controllers.ctc import damping_torque


@dataclass(frozen=True)
class JointSample:
    """A joint-state sample: stamp, q, q', and the torque applied over the interval since the previous
    sample (the plant's reported effort, or the last command: observer.input)."""
    stamp_ns: int
    q: np.ndarray
    qd: np.ndarray
    tau_applied: np.ndarray


@dataclass(frozen=True)
class EstimateResult:
    """tau_hat [N m] at the sample; event 'reset' | 'advance' | 'hold' (the same sample again: no step)."""
    stamp_ns: int
    tau_hat: np.ndarray
    event: str


class ElObserverLoop:
    """An observer of observers/el_dob.py (ndob, ldob, velocity_ldob, none) stepped sample by sample."""

    def __init__(self, observer, max_gap_s):
        self.observer = observer
        self.max_gap_s = float(max_gap_s)
        self._prev = None            # (stamp_ns, q, qd) of the last sample stepped

    def last_stamp_ns(self):
        """Stamp of the last sample stepped (None before the first)."""
        return None if self._prev is None else self._prev[0]

    def restart(self):
        """The next sample restarts the observer (after a failed control law)."""
        self.observer.initialized = False

    def step(self, s: JointSample) -> EstimateResult:
        obs, prev = self.observer, self._prev
        if prev is None or not obs.initialized or (s.stamp_ns - prev[0]) * 1e-9 > self.max_gap_s:
            obs.reset(s.q, s.qd)
            event = 'reset'
        elif s.stamp_ns != prev[0]:
            obs.advance(prev[1], prev[2], s.tau_applied, (s.stamp_ns - prev[0]) * 1e-9, s.q, s.qd)
            event = 'advance'
        else:
            event = 'hold'
        self._prev = (s.stamp_ns, s.q, s.qd)
        return EstimateResult(s.stamp_ns, obs.estimate(s.qd), event)


# --------------------------------------------------------------------------- teleoperation (seed 003, (61)-(70))
def _stamp_ns(stamp):
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass(frozen=True)
class TeleopSample:
    """One own state sample of a teleoperation side with everything its step uses (units SI, base frame):
    q, q', q'' [rad, rad/s, rad/s^2] and the joint torque applied over the interval that ended at it (the
    plant's reported effort) [N m]; the other side's channel x, x', x'' [m, m/s, m/s^2]; f_h, the operator's
    force on the master handle as the master's sensor reads it [N], and f_e, the environment's force on the
    slave (the slave's sensor reading, negated) [N]. f_hat: the observer node's estimate of this sample
    (observer.mode node), None for the side's own NDOB."""
    stamp_ns: int
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau_applied: np.ndarray
    other_x: np.ndarray
    other_xd: np.ndarray
    other_xdd: np.ndarray
    f_h: np.ndarray
    f_e: np.ndarray
    f_hat: np.ndarray = None


@dataclass(frozen=True)
class TeleopResult:
    """tau: the joint torque command [N m] (the safe damping torque when the law failed); f_hat: the NDOB
    estimate [N] (zeros without an observer, NaN when the law failed); x, xd, xdd: the own channel of the
    sample; event 'first' (no NDOB step: no interval yet) | 'advance' | 'hold' (the same sample again) |
    'failed' (error says why)."""
    stamp_ns: int
    tau: np.ndarray
    f_hat: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    event: str
    error: str = ''
    saturated: bool = False


def teleop_sample(n, js, acc, channel, fh, fe, f_hat=None):
    """(why, sample) from one sample's messages (duck-typed: sensor_msgs/JointState, the sim_truth
    accelerations, the other side's MultiDOFJointTrajectory channel, the master's and the slave's
    WrenchStamped sensor readings, optionally the observer node's WrenchStamped) of an n-joint side: why 'size'
    or 'nan' for unusable ones (sample None for 'size'), else None. The nodes and the offline re-run read
    through here."""
    if len(js.position) != n or len(js.velocity) != n or len(js.effort) != n or len(acc) != n:
        return 'size', None
    if (not channel.points or not channel.points[0].transforms or not channel.points[0].velocities
            or not channel.points[0].accelerations):
        return 'size', None
    pt = channel.points[0]
    vec = lambda v: np.array([v.x, v.y])  # noqa: E731
    s = TeleopSample(
        _stamp_ns(js.header.stamp), np.asarray(js.position, dtype=float), np.asarray(js.velocity, dtype=float),
        np.asarray(acc, dtype=float), np.asarray(js.effort, dtype=float), vec(pt.transforms[0].translation),
        vec(pt.velocities[0].linear), vec(pt.accelerations[0].linear), vec(fh.wrench.force),
        -vec(fe.wrench.force),                                   # the slave's sensor reads -f_e
        None if f_hat is None else vec(f_hat.wrench.force))
    arrays = [s.q, s.qd, s.qdd, s.tau_applied, s.other_x, s.other_xd, s.other_xdd, s.f_h, s.f_e]
    if s.f_hat is not None:
        arrays.append(s.f_hat)
    if not all(np.all(np.isfinite(a)) for a in arrays):
        return 'nan', s
    return None, s


def _errors(side, s, x, xd):
    """Position and velocity errors dx = x_m - x_s, dx' of (61)/(62), seen from this side."""
    if side.role == 'master':
        return x - s.other_x, xd - s.other_xd
    return s.other_x - x, s.other_xd - xd


class TeleopSideLoop:
    """One side of the 4-channel teleoperation (controllers/teleop.FourChannelSide) stepped sample by sample:
    the NDOB advance over the interval that ended at the sample (unless the observer is a node of its own:
    the sample's f_hat), then the control law (61)/(62), tau = J^T f (49)."""

    def __init__(self, side, damping, control_period, external_observer=False):
        self.side = side
        self.damping = np.asarray(damping, dtype=float)
        self.period = float(control_period)
        self.external = bool(external_observer)
        self.prev_ns = None          # the last sample stepped

    def safe_torque(self, qd):
        """-D q' within the torque limit (zero velocity assumed where q' is unusable)."""
        qd = qd if qd is not None and np.all(np.isfinite(qd)) else np.zeros(self.side.n)
        return damping_torque(qd, self.damping, self.side.torque_limit)

    def step(self, s: TeleopSample) -> TeleopResult:
        side = self.side
        x, xd, xdd = side.cartesian_state(s.q, s.qd, s.qdd)
        dx, dxd = _errors(side, s, x, xd)
        dt = (s.stamp_ns - self.prev_ns) * 1e-9 if self.prev_ns is not None else self.period
        event = 'first' if self.prev_ns is None else ('advance' if s.stamp_ns != self.prev_ns else 'hold')
        try:
            if self.external:
                if side.use_observer:
                    side.f_hat = np.array(s.f_hat, dtype=float)
            elif event == 'advance':
                # The force applied over the interval that ended at this sample: J^-T tau (49).
                f_applied = np.linalg.solve(side.model.jacobian(s.q).T, s.tau_applied)
                side.observe(s.q, s.qd, s.qdd, f_applied, s.f_h, s.f_e, dx, dxd, dt)
            self.prev_ns = s.stamp_ns
            out = side.control(s.q, s.qd, s.other_x, s.other_xd, s.other_xdd, s.f_h, s.f_e, dt)
            tau = out['tau']
            if not np.all(np.isfinite(tau)):
                raise FloatingPointError(f'non-finite torque {tau}')
        except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
            # At a singular Jacobian (q2 = 0) or with a non-finite result: never send it, damp.
            return TeleopResult(s.stamp_ns, self.safe_torque(s.qd), np.full(side.n, np.nan), x, xd, xdd, 'failed',
                                str(exc), side.saturated)
        f_hat = out['f_hat'] if side.use_observer else np.zeros(side.n)
        return TeleopResult(s.stamp_ns, tau, f_hat, x, xd, xdd, event, '', side.saturated)


class TeleopObserverLoop:
    """The NDOB (69)/(70) of one side alone (the teleop observer node): the same advance as TeleopSideLoop's,
    so that a controller using its estimate computes what the embedded one would."""

    def __init__(self, side):
        self.side = side
        self.prev_ns = None

    def step(self, s: TeleopSample) -> TeleopResult:
        side = self.side
        x, xd, xdd = side.cartesian_state(s.q, s.qd, s.qdd)
        event = 'first' if self.prev_ns is None else ('advance' if s.stamp_ns != self.prev_ns else 'hold')
        try:
            if event == 'advance':
                dx, dxd = _errors(side, s, x, xd)
                f_applied = np.linalg.solve(side.model.jacobian(s.q).T, s.tau_applied)
                side.observe(s.q, s.qd, s.qdd, f_applied, s.f_h, s.f_e, dx, dxd, (s.stamp_ns - self.prev_ns) * 1e-9)
            self.prev_ns = s.stamp_ns
        except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
            return TeleopResult(s.stamp_ns, np.full(side.n, np.nan), np.full(side.n, np.nan), x, xd, xdd, 'failed',
                                str(exc), side.saturated)
        return TeleopResult(s.stamp_ns, np.full(side.n, np.nan), side.f_hat.copy(), x, xd, xdd, event, '',
                            side.saturated)


class LockstepPairing:
    """trigger: state: which own sample a teleoperation node steps next. Own sample k is complete when its
    joint state, acceleration and own force-sensor reading are in; it can be stepped when the other side's
    channel and force of sample k-1 are in too (of the shared held start state: of that sample itself), a
    fixed one-period channel delay. Streams keep their newest `keep` stamps."""

    OWN = ('state', 'truth', 'own_wrench')

    def __init__(self, period_ns, keep=8, extra_own=()):
        self.period_ns = int(period_ns)
        self.keep = int(keep)
        self.own = self.OWN + tuple(extra_own)
        self.streams = {k: {} for k in self.own + ('channel', 'other_wrench')}
        self.done_ns = None
        self.start_ns = None

    def add(self, stream, stamp_ns, value):
        by = self.streams[stream]
        by[stamp_ns] = value
        if len(by) > self.keep:
            del by[min(by)]

    def next_complete(self, streams=None):
        """The oldest own sample after the last one stepped whose own messages (of `streams`, default all the
        own streams) are all in, or None."""
        streams = streams or self.own
        common = set(self.streams[streams[0]])
        for k in streams[1:]:
            common &= set(self.streams[k])
        ready = sorted(s for s in common if self.done_ns is None or s > self.done_ns)
        if not ready:
            return None
        if self.start_ns is None:
            self.start_ns = ready[0]
        return ready[0]

    def other_of(self, s):
        """(channel, force) of the other side that own sample s is stepped with, or None while missing."""
        other = s - self.period_ns if s > self.start_ns else s
        ch, fo = self.streams['channel'].get(other), self.streams['other_wrench'].get(other)
        return None if ch is None or fo is None else (ch, fo)

    def get(self, stream, s):
        return self.streams[stream].get(s)
