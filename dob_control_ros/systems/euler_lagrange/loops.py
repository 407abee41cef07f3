"""The Euler-Lagrange robots' observer loop: the step contract the CTC node and the offline re-run share
(no ROS). One frozen sample per state sample the controller acts on; the per-sample logic (restart after a
gap or a failure, hold on a repeated sample, advance with the torque applied over the interval) is written
here once; observers/el_dob.py does the algebra.

Units: stamps in integer nanoseconds of the plant's clock; q [rad], q' [rad/s]; torques [N m]."""
from dataclasses import dataclass

import numpy as np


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
