"""The C-NRIC arm's control loop: the step contract the node and the offline re-run share (no ROS).

Per good joint-state sample: restart the nominal robot at the sample after an interruption (the first
sample, a rejected one, a failed law), bring it to the sample's time (the catch-up after a missed sample,
schema.cnric_timing), evaluate the reference, and step ConstrainedNric over the horizon. Written once here;
controllers/cnric.py does the algebra. The 2 kHz node calls it every tick: one small result per tick, the
controller's buffers are preallocated.

Units: stamps in integer nanoseconds of the plant's clock; q [rad], q' [rad/s]; times [s]."""
from dataclasses import dataclass

import numpy as np

from dob_control_ros.systems.arm_cnric.schema import cnric_timing


@dataclass(frozen=True)
class CnricTick:
    """out: the ConstrainedNric step (tau, tau_c, tau_a, e_nr, lam, phi_n, gtmu, status, ...); q_n, qd_n: the
    nominal robot after the catch-up, before the step; the reference; catch_up and dt [s]."""
    out: object
    q_n: np.ndarray
    qd_n: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    qdd_d: np.ndarray
    catch_up: float
    dt: float
    restarted: bool


class CnricLoop:
    def __init__(self, controller, reference, params):
        self.ctl, self.ref, self.p = controller, reference, params
        self.prev_stamp_ns = None      # the last good sample; None: restart the nominal robot
        self.horizon = None            # how far the last step advanced the nominal robot
        self.t_ref0 = None             # the reference is timed from the first good sample

    def interrupt(self):
        """A rejected sample or a failed law: the next good sample restarts the nominal robot."""
        self.prev_stamp_ns = None

    def step(self, stamp_ns, q, qd) -> CnricTick:
        """One tick; an exception (pinocchio, ProxSuite, a non-finite torque) leaves the loop interrupted."""
        if self.t_ref0 is None:
            self.t_ref0 = stamp_ns
        restarted = self.prev_stamp_ns is None
        if restarted:
            self.ctl.reset(q, qd)
        catch_up, dt = cnric_timing(self.p, self.prev_stamp_ns, stamp_ns, self.horizon)
        q_d, qd_d, qdd_d = self.ref((stamp_ns - self.t_ref0) * 1e-9)
        self.prev_stamp_ns = None
        # A sample later than the last step's horizon (a missed one): bring the nominal robot to this sample's
        # time first, so that e_nr compares the two robots at the same instant.
        self.ctl.advance_nominal(catch_up)
        q_n, qd_n = self.ctl.q_n.copy(), self.ctl.qd_n.copy()
        out = self.ctl.step(q, qd, q_d, qd_d, qdd_d, dt=dt)
        self.horizon = dt
        if not np.all(np.isfinite(out.tau)):
            raise FloatingPointError(f'non-finite torque {out.tau}')
        self.prev_stamp_ns = stamp_ns
        return CnricTick(out, q_n, qd_n, q_d, qd_d, qdd_d, catch_up, dt, restarted)
