"""The wheeled robot's observer loop: the one step contract the node and the offline re-run share (no ROS).

A loop object is built once from validated parameters and stepped with one frozen sample per observer step;
it returns a frozen result. The controller node (embedded observer), the observer node and the offline re-run
(observer_replay.py) all call :meth:`WmrObserverLoop.step`: the per-sample logic (restart from the last
estimate, the interval, the input) is written here once.

Units: stamps in integer nanoseconds of the plant's clock, xi = (x [m], y [m], yaw [rad]) of the head point,
u = (v [m/s], w [rad/s]), d_hat in m/s (the velocity disturbance d_v of seed 000, eq. (1)).
"""
import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from dob_control_ros.evaluation.metrics import stamp_ns
from dob_control_ros.models.unicycle import yaw_from_quaternion
from dob_control_ros.observers.wmr_dob import make_wmr_observer


def odom_to_xi(msg):
    """nav_msgs/Odometry -> xi = [x, y, yaw] (the one conversion the nodes and the re-run use)."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    return np.array([float(p.x), float(p.y),
                     yaw_from_quaternion(float(q.x), float(q.y), float(q.z), float(q.w))])


def odom_problem(msg, expected_frame, now_ns, timeout_s):
    """Why an odometry message cannot be used ('missing', 'nan', 'frame', 'stale': older than timeout_s by
    now_ns, 0 = off), or '' if it can. The controller node and the observer node both check with it."""
    if msg is None:
        return 'missing'
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    if not all(math.isfinite(x) for x in (p.x, p.y, q.x, q.y, q.z, q.w, t.linear.x, t.angular.z)):
        return 'nan'
    if msg.header.frame_id != expected_frame:
        return 'frame'
    if timeout_s > 0.0 and (now_ns - stamp_ns(msg)) * 1e-9 > timeout_s:
        return 'stale'
    return ''


@dataclass(frozen=True)
class ObserverSample:
    """One observer step's input.

    stamp_ns: the odometry sample's header stamp; xi: its pose; u: the input applied since the previous
    step (the measured mean wheel input, or the previous command), ignored on a restart; restart: the input
    was interrupted since the previous step (or this is the first): continue from the last estimate."""
    stamp_ns: int
    xi: Tuple[float, float, float]
    u: Optional[Tuple[float, float]]
    restart: bool = False


@dataclass(frozen=True)
class ObserverResult:
    """stamp_ns: the sample answered; d_hat [m/s]; event: 'reset' or 'advance'; dt [s]: the interval
    advanced over (0.0 on a reset)."""
    stamp_ns: int
    d_hat: float
    event: str
    dt: float


class WmrObserverLoop:
    """DOB1 / DOB2 / none of seed 000 stepped sample by sample (observers/wmr_dob.py does the algebra)."""

    def __init__(self, kind, sample_time, dob1_gain=10.0, dob2_frequencies=(1.0, 2.0),
                 dob2_poles=(-2.0, -2.5, -3.0, -3.5)):
        self.kind = kind
        self.observer = make_wmr_observer(kind, float(sample_time), dob1_gain, dob2_frequencies, dob2_poles)
        self._prev = None            # (xi, stamp_ns) of the last step
        self._last_state = None      # the observer's estimate state there (a restart continues from it)

    @classmethod
    def from_params(cls, p):
        """From a node's flat parameters (schema.DRMPC_PARAMS / OBSERVER_PARAMS names); ValueError if bad."""
        return cls(p['observer.type'], p['control_period'], p['observer.dob1_gain'], p['observer.dob2_frequencies'],
                   p['observer.dob2_poles'])

    def step(self, sample: ObserverSample) -> ObserverResult:
        xi = np.asarray(sample.xi, dtype=float)
        obs = self.observer
        if sample.restart or self._prev is None:
            obs.reset(xi, self._last_state)
            event, dt = 'reset', 0.0
        else:
            prev_xi, prev_stamp = self._prev
            dt = (sample.stamp_ns - prev_stamp) * 1e-9
            obs.advance(prev_xi, sample.u, dt, xi)
            event = 'advance'
        d_hat = float(obs.estimate(xi))
        self._last_state = obs.estimate_state(xi)
        self._prev = (xi, sample.stamp_ns)
        return ObserverResult(sample.stamp_ns, d_hat, event, dt)
