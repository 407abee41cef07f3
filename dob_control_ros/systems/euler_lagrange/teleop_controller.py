"""One side (master or slave) of the NDOB 4-channel bilateral teleoperation (seed 003, eqs. 61-62 and
69-70): controllers/teleop.py does the work, this node moves messages.

Per tick (control_period; trigger: timer):
  1. the newest own joint state with its acceleration (P/joint_states + P/sim_truth of the same stamp),
     the other side's channel (x, x', x''), f_h (master's sensed wrench) and f_e (minus the slave's);
     anything non-finite or older than state_timeout_s: safe torque -D q' and a diagnostic ERROR;
  2. advance the NDOB with this sample (the torque applied over the interval that ended at it, from the
     plant's reported effort), then compute f = (61) or (62), tau = J^T f;
  3. publish the command (stamp = our clock), our channel and the estimate (stamp = the sample's).

With trigger: state (plants in lockstep on one simulated time base) the same step runs once per own state
sample k, as soon as the other side's channel and force of sample k-1 are there (the held start state: of
that state): a fixed one-period channel delay instead of whatever arrived last, so the run no longer depends
on the machine's timing. Our channel of sample k goes out as soon as sample k is complete (it depends on our
state only), the command carries the state's stamp (the lockstep plant pairs it by that), and a watchdog
reports (diagnostics ERROR) when no step could run for state_timeout_s; the plant itself applies the safe
torque when an answer does not come.
"""
import copy
import math

import numpy as np
from geometry_msgs.msg import Transform, Twist, WrenchStamped
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from dob_control_ros.systems.euler_lagrange import interface as iface
from dob_control_ros.controllers.ctc import damping_torque
from dob_control_ros.controllers.teleop import FourChannelSide
from dob_control_ros.systems.euler_lagrange.schema import TELEOP_PARAMS, make_model, per_joint
from dob_control_ros.nodes.common import (latest_only_qos, DobNode, LoopStats, ParameterError, declare_parameters, latched_depth,
                                          monotonic_s, ns_to_stamp, observer_controller_health, reliable_qos, run_node,
                                          stamp_to_ns)


def teleop_side_from_params(p, model):
    n = model.dof
    try:
        return FourChannelSide(
            model, p['role'], per_joint(p, 'gains.k_v', n, positive=True), per_joint(p, 'gains.k_p', n, positive=True),
            per_joint(p, 'gains.c_mf', n, positive=True), per_joint(p, 'gains.c_sf', n, positive=True),
            per_joint(p, 'observer.gain', n, positive=True), p['gains.gamma'], p['observer.enabled'],
            p['signal_filter_hz'], p['use_acceleration_channel'],
            per_joint(p, 'force_limit', n, math.inf, positive=True, allow_inf=True),
            per_joint(p, 'torque_limit', n, math.inf, positive=True, allow_inf=True),
            per_joint(p, 'observer.bound', n, math.inf, positive=True, allow_inf=True))
    except ValueError as exc:
        raise ParameterError(f"parameter 'gains.*' / 'observer.*': {exc}") from None


class TeleopController(DobNode):
    events_executor = True

    def __init__(self):
        super().__init__('teleop_controller')
        p = self.p = declare_parameters(self, TELEOP_PARAMS)
        if p['model.type'] != 'two_link':
            raise ParameterError("parameter 'model.type' must be 'two_link': the 4-channel law needs a square "
                                 'task-space Jacobian (planar 2-joint arm, seed 003 Fig. 13)')
        self.model = make_model(p)
        n = self.n = self.model.dof
        self.side = teleop_side_from_params(p, self.model)
        self.damping = per_joint(p, 'safe_damping', n)
        self.names = list(self.model.joint_names)
        self.js = None
        self.js_by_stamp = {}
        self.truth = {}
        self.own_wrench = {}            # stamp -> q'' (a few recent samples, to pair with the joint state)
        self.channel = None
        self.f_h = self.f_e = None
        self.prev = None           # (stamp_ns, f_applied over the next interval) of the last good sample
        self.input_state = 'waiting'
        self.rejected = {'nan': 0, 'size': 0, 'stale': 0, 'missing': 0}
        self.stats = LoopStats(p['control_period'])
        self.saturated_ticks = 0

        pre, other = p['topic_prefix'], p['other_prefix']
        qos = reliable_qos(latched_depth(p['control_period']), latched_history=True)
        self.pub_cmd = self.create_counted_publisher(JointState, iface.topic(pre, iface.JOINT_COMMANDS), qos)
        self.pub_channel = self.create_counted_publisher(MultiDOFJointTrajectory, iface.topic(pre, iface.CHANNEL), qos)
        self.pub_est = self.create_counted_publisher(WrenchStamped, iface.topic(pre, iface.ESTIMATE), qos)
        # trigger: state steps on every sample and pairs the other side's messages by stamp: none may be dropped.
        # The other side's channel and force come from our own nodes (transient-local publishers): a subscription
        # matched late still gets their start state, which the other side sends only until its plant starts.
        # Our own plant's topics stay volatile (any plant matches): its held start state repeats until answered.
        sub_qos = reliable_qos(8) if p['trigger'] == 'state' else latest_only_qos()
        other_qos = reliable_qos(8, latched_history=True) if p['trigger'] == 'state' else latest_only_qos()
        self.create_subscription(JointState, iface.topic(pre, iface.JOINT_STATES), self.on_state, sub_qos)
        self.create_subscription(JointTrajectory, iface.topic(pre, iface.SIM_TRUTH), self.on_truth, sub_qos)
        self.create_subscription(MultiDOFJointTrajectory, iface.topic(other, iface.CHANNEL), self.on_channel, other_qos)
        own_is_master = p['role'] == 'master'
        self.create_subscription(WrenchStamped, iface.topic(p['master_prefix'], iface.SENSED_WRENCH), self.on_fh,
                                 sub_qos if own_is_master else other_qos)
        self.create_subscription(WrenchStamped, iface.topic(p['slave_prefix'], iface.SENSED_WRENCH), self.on_fe,
                                 other_qos if own_is_master else sub_qos)
        self.cmd_msg = JointState(name=self.names)
        self.chan_msg = MultiDOFJointTrajectory(joint_names=['end_effector'])
        self.chan_pt = MultiDOFJointTrajectoryPoint(transforms=[Transform()], velocities=[Twist()],
                                                    accelerations=[Twist()])
        self.chan_msg.points = [self.chan_pt]
        self.est_msg = WrenchStamped()
        self.est_msg.header.frame_id = 'base'
        self.state_mode = p['trigger'] == 'state'
        self.other_channel = {}         # trigger: state: stamp -> the other side's channel / force message
        self.other_wrench = {}
        self.done_ns = None             # trigger: state: the last own sample stepped
        self.start_answer = None        # ... our command answering the held start state (sent again while held)
        self.start_ns = None            # ... the first own sample (the plants' held start, shared)
        self.channel_sent_ns = None
        self.last_step_wall_ns = None
        self.period_ns = int(round(p['control_period'] * 1e9))
        self.get_logger().info(f"{p['role']} controller up: observer {'on' if p['observer.enabled'] else 'off'}, "
                               f"period {p['control_period']} s, signal filter {p['signal_filter_hz']} Hz, "
                               f"trigger {p['trigger']}")

    # ---------------------------------------------------------------- inputs
    activation_wait_s = 10.0

    active = False

    def activate(self):
        self.active = True
        if self.state_mode:
            self.timer = self.create_timer(0.5 * self.p['state_timeout_s'], self.watchdog)
        else:
            self.timer = self.create_timer(self.p['control_period'], self.tick)

    # The joint state and its acceleration (sim_truth) arrive as two messages: keep a few of each and
    # use the newest stamp that has both.
    def on_state(self, msg):
        s = stamp_to_ns(msg.header.stamp)
        if self.state_mode and s == self.start_ns and self.start_answer is not None:
            # The plant still holds its start state: our answer to it may have been lost to a late match.
            self.pub_cmd(self.start_answer)
        self.js_by_stamp[s] = msg
        if len(self.js_by_stamp) > 8:
            del self.js_by_stamp[min(self.js_by_stamp)]
        self._pair()

    def on_truth(self, msg):
        self.truth[stamp_to_ns(msg.header.stamp)] = msg.points[0].accelerations if msg.points else ()
        if len(self.truth) > 8:
            del self.truth[min(self.truth)]
        self._pair()

    def _pair(self):
        if self.state_mode:
            self._step_ready_samples()
            return
        both = set(self.js_by_stamp).intersection(self.truth).intersection(self.own_wrench)
        if both:
            s = max(both)
            self.js = self.js_by_stamp[s]
            # The own force sensor at the same instant as the acceleration: the master's f_h holds the
            # hand's inertial reaction -M_h x'', which must match the x'' the NDOB (69) uses.
            if self.p['role'] == 'master':
                self.f_h = self.own_wrench[s]
            else:
                self.f_e = self.own_wrench[s]

    def _own_wrench(self, msg):
        self.own_wrench[stamp_to_ns(msg.header.stamp)] = msg
        if len(self.own_wrench) > 8:
            del self.own_wrench[min(self.own_wrench)]
        self._pair()

    def on_channel(self, msg):
        self.channel = msg
        if self.state_mode:
            self._keep(self.other_channel, msg)

    def on_fh(self, msg):
        if self.p['role'] == 'master':
            self._own_wrench(msg)
        else:
            self.f_h = msg
            if self.state_mode:
                self._keep(self.other_wrench, msg)

    def on_fe(self, msg):
        if self.p['role'] == 'slave':
            self._own_wrench(msg)
        else:
            self.f_e = msg
            if self.state_mode:
                self._keep(self.other_wrench, msg)

    def _keep(self, by_stamp, msg):
        by_stamp[stamp_to_ns(msg.header.stamp)] = msg
        if len(by_stamp) > 8:
            del by_stamp[min(by_stamp)]
        self._step_ready_samples()

    # ---------------------------------------------------------------- trigger: state
    def _step_ready_samples(self):
        """Step every own sample, oldest first, whose inputs are all there (see the module doc)."""
        while self.active_state_mode:
            ready = sorted(s for s in set(self.js_by_stamp).intersection(self.truth).intersection(self.own_wrench)
                           if self.done_ns is None or s > self.done_ns)
            if not ready:
                return
            s = ready[0]
            if self.start_ns is None:
                self.start_ns = s
            self.js = self.js_by_stamp[s]
            if s != self.channel_sent_ns or s == self.start_ns:
                # Once per sample; the held start state's again each time it comes (the plant repeats it while
                # braked): the other side may not have been listening yet.
                self.publish_own_channel(None, repeat=True)
            other = s - self.period_ns if s > self.start_ns else s
            ch, fo = self.other_channel.get(other), self.other_wrench.get(other)
            if ch is None or fo is None:
                return                                  # wait for the other side's sample k-1
            own = self.own_wrench[s]
            fh, fe = (own, fo) if self.p['role'] == 'master' else (fo, own)
            now_ns = self.now_ns()
            start = monotonic_s()
            self.stats.tick_start(now_ns * 1e-9)
            why, v = self._values(self.js, self.truth[s], ch, fh, fe)
            self.done_ns = s
            self.last_step_wall_ns = now_ns
            self._step(why, v, s)
            if s == self.start_ns and self.input_state != 'waiting':
                self.start_answer = copy.deepcopy(self.cmd_msg)
            self.stats.tick_end(monotonic_s() - start)

    @property
    def active_state_mode(self):
        return self.state_mode and self.active

    def watchdog(self):
        """trigger: state: report (not act: the lockstep plant applies the safe torque itself) when no step could
        run for state_timeout_s after the first one."""
        if self.last_step_wall_ns is None:
            return
        if (self.now_ns() - self.last_step_wall_ns) * 1e-9 > self.p['state_timeout_s'] and self.input_state != 'stale':
            self.rejected['stale'] += 1
            self.input_state = 'stale'
            self.get_logger().error('no complete input (own state, other side\'s channel and force) for '
                                    f"{self.p['state_timeout_s']} s", throttle_duration_sec=1.0)

    # ---------------------------------------------------------------- inputs
    def _inputs(self, now_ns):
        """(why, values): why None when everything is fresh and finite."""
        js, ch, fh, fe = self.js, self.channel, self.f_h, self.f_e
        if js is None or ch is None or fh is None or fe is None:
            return 'missing', None
        s = stamp_to_ns(js.header.stamp)
        acc = self.truth.get(s)
        if acc is None:
            return 'missing', None
        why, v = self._values(js, acc, ch, fh, fe)
        if why is not None:
            return why, v
        timeout = self.p['state_timeout_s']
        for m in (js, ch, fh, fe):
            if (now_ns - stamp_to_ns(m.header.stamp)) * 1e-9 > timeout:
                return 'stale', v
        return None, v

    def _values(self, js, acc, ch, fh, fe):
        """(why, values) of one sample's messages: why 'size' or 'nan' for unusable ones, else None."""
        s = stamp_to_ns(js.header.stamp)
        if len(js.position) != self.n or len(js.velocity) != self.n or len(js.effort) != self.n or len(acc) != self.n:
            return 'size', None
        if not ch.points or not ch.points[0].transforms or not ch.points[0].velocities or not ch.points[0].accelerations:
            return 'size', None
        pt = ch.points[0]
        v = {
            'q': np.asarray(js.position, dtype=float), 'qd': np.asarray(js.velocity, dtype=float),
            'tau': np.asarray(js.effort, dtype=float), 'qdd': np.asarray(acc, dtype=float),
            'ox': np.array([pt.transforms[0].translation.x, pt.transforms[0].translation.y]),
            'oxd': np.array([pt.velocities[0].linear.x, pt.velocities[0].linear.y]),
            'oxdd': np.array([pt.accelerations[0].linear.x, pt.accelerations[0].linear.y]),
            'f_h': np.array([fh.wrench.force.x, fh.wrench.force.y]),
            'f_e': -np.array([fe.wrench.force.x, fe.wrench.force.y]),   # slave's sensor reads -f_e
            'stamp': s,
        }
        if not all(np.all(np.isfinite(x)) for k, x in v.items() if k != 'stamp'):
            return 'nan', v
        return None, v

    # ---------------------------------------------------------------- loop
    def tick(self):
        """trigger: timer: one step with the newest inputs; the command is stamped with our clock."""
        start = monotonic_s()
        now_ns = self.now_ns()
        self.stats.tick_start(now_ns * 1e-9)
        why, v = self._inputs(now_ns)
        self._step(why, v, now_ns)
        self.stats.tick_end(monotonic_s() - start)

    def _step(self, why, v, cmd_stamp_ns):
        """Control law (or the safe torque) for one sample's inputs; publishes the command, estimate, channel."""
        side = self.side
        f_hat = np.full(self.n, math.nan)
        if why is not None:
            if why != 'missing' or self.input_state not in ('waiting', 'missing'):
                self.rejected[why] += 1
            if why != self.input_state and self.input_state != 'waiting':
                self.get_logger().error(f'input rejected ({why}): safe damping torque', throttle_duration_sec=1.0)
            self.input_state = why if not (why == 'missing' and self.input_state == 'waiting') else 'waiting'
            qd = v['qd'] if v is not None and np.all(np.isfinite(v['qd'])) else np.zeros(self.n)
            tau = damping_torque(qd, self.damping, side.torque_limit)
            if self.js is not None and not self.state_mode:
                self.publish_own_channel(cmd_stamp_ns)
            if self.input_state == 'waiting':
                # Not controlling yet: send nothing, so the plant keeps its brakes on (an inactive
                # ros2_control controller does not write commands either).
                return
        else:
            self.input_state = 'ok'
            q, qd, qdd = v['q'], v['qd'], v['qdd']
            x, xd, xdd = side.cartesian_state(q, qd, qdd)
            if self.p['role'] == 'master':
                dx, dxd = x - v['ox'], xd - v['oxd']
            else:
                dx, dxd = v['ox'] - x, v['oxd'] - xd
            s = v['stamp']
            dt = (s - self.prev) * 1e-9 if self.prev is not None else self.p['control_period']
            try:
                if self.prev is not None and s != self.prev:
                    # The force applied over the interval that ended at this sample: J^-T tau (49).
                    f_applied = np.linalg.solve(self.model.jacobian(q).T, v['tau'])
                    side.observe(q, qd, qdd, f_applied, v['f_h'], v['f_e'], dx, dxd, dt)
                self.prev = s
                out = side.control(q, qd, v['ox'], v['oxd'], v['oxdd'], v['f_h'], v['f_e'], dt)
                tau = out['tau']
                if not np.all(np.isfinite(tau)):
                    raise FloatingPointError(f'non-finite torque {tau}')
                f_hat = out['f_hat'] if side.use_observer else np.zeros(self.n)
            except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
                # At a singular Jacobian (q2 = 0) or with a non-finite result: never send it, damp.
                self.rejected['compute'] = self.rejected.get('compute', 0) + 1
                self.get_logger().error(f'control law failed ({exc}): safe damping torque', throttle_duration_sec=1.0)
                tau = damping_torque(qd, self.damping, side.torque_limit)
                f_hat = np.full(self.n, math.nan)
            self.saturated_ticks += int(side.saturated)
            self.publish_channel(s, x, xd, xdd)
        self.cmd_msg.header.stamp = ns_to_stamp(cmd_stamp_ns)
        self.cmd_msg.effort = [float(t) for t in tau]
        self.pub_cmd(self.cmd_msg)
        self.est_msg.header.stamp = self.js.header.stamp
        self.est_msg.wrench.force.x, self.est_msg.wrench.force.y = float(f_hat[0]), float(f_hat[1])
        self.pub_est(self.est_msg)

    def publish_own_channel(self, now_ns, repeat=False):
        """Send our own end-effector state from the newest sample even while we cannot control: each side
        needs the other's channel before it can (otherwise neither would ever start). now_ns None: no staleness
        test (trigger: state, where the sample has just arrived); repeat: also if this sample's was sent."""
        js = self.js
        s = stamp_to_ns(js.header.stamp)
        acc = self.truth.get(s)
        if acc is None or len(acc) != self.n or len(js.position) != self.n or len(js.velocity) != self.n:
            return
        q, qd, qdd = (np.asarray(a, dtype=float) for a in (js.position, js.velocity, acc))
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
            return
        if now_ns is not None and (now_ns - s) * 1e-9 > self.p['state_timeout_s']:
            return
        self.publish_channel(s, *self.side.cartesian_state(q, qd, qdd), repeat=repeat)

    def publish_channel(self, stamp_ns, x, xd, xdd, repeat=False):
        if self.state_mode and stamp_ns == self.channel_sent_ns and not repeat:
            return                                       # sent when the sample was complete
        self.channel_sent_ns = stamp_ns
        m, pt = self.chan_msg, self.chan_pt
        m.header.stamp = ns_to_stamp(stamp_ns)
        pt.transforms[0].translation.x, pt.transforms[0].translation.y = float(x[0]), float(x[1])
        pt.velocities[0].linear.x, pt.velocities[0].linear.y = float(xd[0]), float(xd[1])
        pt.accelerations[0].linear.x, pt.accelerations[0].linear.y = float(xdd[0]), float(xdd[1])
        self.pub_channel(m)

    def health(self):
        return observer_controller_health(self.stats, self.rejected, self.input_state, self.side.saturated, 'input',
                                          {'observer_saturated_ticks': self.saturated_ticks})


def main(args=None):
    run_node(TeleopController, args)


if __name__ == '__main__':
    main()
