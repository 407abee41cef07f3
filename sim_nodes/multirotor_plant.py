"""Simulated quadrotor (seed 002): the rigid body of models/multirotor.QuadrotorBody with its own attitude
controller (geometric, on SO(3)) inside, as a flight controller would run it. The true parameters and the true
disturbances live here, not in the controllers.

Each tick (step_period) the plant integrates over the wall-clock time since the last tick, in RK4 steps of at
most step_period / integration_substeps, running the attitude loop at each (1 kHz by default), and publishes
/quad/odometry (optionally with noise and a delay of whole steps) and /quad/true_disturbance. A command
(RollPitchYawrateThrust on sensor_msgs/JointState, systems/multirotor/interface.py) takes effect when it
arrives; the yaw reference integrates its yaw rate. Until its first valid command the vehicle is held at its
start state (not armed: the physics do not run, odometry repeats the start), so a controller that starts late
finds it where the scenario put it. A command with other names, a wrong size or a non-finite
value is refused (the previous one stays), and when no valid command is younger than cmd_timeout_s the plant
holds level attitude and the altitude where the commands stopped (diagnostics WARN), as a flight controller's
failsafe does: thrust = T_hover (1 + (k_p (z_hold - z) - k_d z') / g) / (cos roll cos pitch), with T_hover learned
from the commanded thrust (a low-pass over FAILSAFE_HOVER_TAU_S), so a payload the controller compensated is
carried by the failsafe too. A constant-thrust failsafe (what this plant had) fell 19 m in 6 s with the hover
scenario's 20 % payload: a dead controller must not drop the vehicle.

Disturbances: constant wind force, gusts (a sum of sines per axis with phases from a seed), a payload the
controller does not know, a thrust-coefficient error.
"""
import math

import numpy as np

# Failsafe altitude hold: a critically damped vertical loop at 2 rad/s (settles in ~2.5 s, slower than the attitude
# loop so level attitude comes first) around a hover thrust learned with a 0.5 s low-pass of the commanded thrust.
FAILSAFE_KP = 4.0      # 1/s^2  (omega_n^2)
FAILSAFE_KD = 4.0      # 1/s    (2 zeta omega_n)
FAILSAFE_HOVER_TAU_S = 0.5
FAILSAFE_HOVER_GAP_S = 0.05   # 5 periods of the 100 Hz commands
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from dob_control_ros.models.multirotor import (AttitudeController, QuadrotorBody, QuadrotorState, quat_from_euler_zyx,
                                               quat_to_rot, rot_to_euler_zyx)
from dob_control_ros.models.sensors import PoseSensor
from dob_control_ros.nodes.common import (LATCHED_DEPTH, AnswerWait, DobNode, LoopStats, ParameterError, command_health,
                                          declare_parameters, monotonic_s, ns_to_stamp, reliable_qos, run_node)
from dob_control_ros.systems.multirotor import interface as iface
from dob_control_ros.systems.multirotor.schema import PLANT_PARAMS, vehicle_from_params
from dob_control_ros import diagnostics_keys as dk

# /diagnostics keys (dob_control_ros/diagnostics_keys.py; written into docs/nodes/ by docgen)
DIAGNOSTICS = (
    *dk.LOOP, *dk.REJECTED, *dk.COMMAND, ('motor_saturated', 'a motor is at its limit now'),
    ('armed', 'the first good command has come (before it the vehicle rests on the ground)'))


class Gusts:
    """F_gust(t) = A_axis sum_i sin(w_i t + phi_axis,i) / sqrt(n): per axis, phases from the seed."""

    def __init__(self, amplitude, frequencies, seed):
        self.A = np.asarray(amplitude, dtype=float)
        self.w = np.asarray(frequencies, dtype=float)
        self.phi = np.random.default_rng(seed).uniform(0.0, 2 * math.pi, (3, max(1, self.w.size)))

    def __call__(self, t):
        if not np.any(self.A) or self.w.size == 0:
            return np.zeros(3)
        return self.A * np.sum(np.sin(self.w[None, :] * t + self.phi[:, :self.w.size]), axis=1) / math.sqrt(self.w.size)


class MultirotorPlant(DobNode):
    def __init__(self):
        super().__init__('multirotor_plant')
        p = self.p = declare_parameters(self, PLANT_PARAMS)
        self.vehicle = vehicle_from_params(p)
        self.body = QuadrotorBody(self.vehicle)
        try:
            self.attitude = AttitudeController(self.vehicle, p['attitude.natural_frequency'], p['attitude.damping'])
        except ValueError as exc:
            raise ParameterError(f"parameter 'attitude.*': {exc}") from None
        self.gusts = Gusts(p['disturbance.gust_amplitude'], p['disturbance.gust_frequencies'], p['disturbance.gust_seed'])
        self.wind = np.asarray(p['disturbance.wind_force'], dtype=float)
        q0 = quat_from_euler_zyx(0.0, 0.0, p['initial_yaw'])
        self.x = QuadrotorState(np.array(p['initial_position'], float), np.zeros(3), q0, np.zeros(3)).vector()
        self.yaw_ref = p['initial_yaw']
        self.failsafe = p['failsafe_thrust'] or p['vehicle.mass'] * self.vehicle.g   # hover thrust estimate
        self.learn_hover = not p['failsafe_thrust']
        self.last_cmd_s = None
        self.z_hold = None                   # failsafe: the altitude to hold (set when the commands stop)
        self.cmd = None                      # (roll, pitch, yaw_rate, thrust)
        # the command's age in this process's own running time: a stall of the plant (or of the whole machine) is
        # not the controller's silence, else the stalled interval is integrated with the failsafe thrust
        self.cmd_age = AnswerWait(p['cmd_timeout_s'])
        self.cmd_state = 'waiting'
        self.armed = False
        self.rejected = {'names': 0, 'size': 0, 'nan': 0, 'stale': 0}
        self.commands_received = 0      # every command callback (a fault relay's deliveries)
        self.last_reject = None
        self.h_max = p['step_period'] / p['integration_substeps']
        try:
            self.sensor = PoseSensor(p['odometry.position_noise_std'], p['odometry.velocity_noise_std'],
                                     p['odometry.attitude_noise_std'], p['odometry.noise_seed'],
                                     p['odometry.position_quantum'], p['step_period'])
        except ValueError as exc:
            raise ParameterError(f"parameter 'odometry.*': {exc}") from None
        self.delayed = []                    # odometry waiting out odometry.delay_steps
        self.stats = LoopStats(p['step_period'])
        qos = reliable_qos(LATCHED_DEPTH, latched_history=True)
        self.pub_odom = self.create_counted_publisher(Odometry, iface.ODOMETRY, qos)
        self.pub_dist = self.create_counted_publisher(WrenchStamped, iface.TRUE_DISTURBANCE, qos)
        self.create_subscription(JointState, iface.COMMAND, self.on_cmd, reliable_qos(10))
        self.odom = Odometry()
        self.odom.header.frame_id, self.odom.child_frame_id = iface.WORLD_FRAME, iface.BODY_FRAME
        self.dist_msg = WrenchStamped()
        self.dist_msg.header.frame_id = iface.WORLD_FRAME
        self.t0_ns = self.last_ns = self.now_ns()
        self.timer = self.create_timer(p['step_period'], self.step)
        self.publish_state(self.t0_ns)
        self.get_logger().info(f"quadrotor up: mass {self.vehicle.mass:.3f} kg (payload {p['disturbance.payload_mass']} kg), "
                               f"k_n error {p['disturbance.thrust_coefficient_error']:+.0%}, wind {self.wind.tolist()} N")

    # ------------------------------------------------------------------ commands
    def on_cmd(self, msg):
        self.commands_received += 1
        self.advance_to(self.now_ns())
        why = None
        if msg.name and tuple(msg.name) != iface.COMMAND_NAMES:
            why = 'names'
        elif len(msg.position) != 4:
            why = 'size'
        elif not all(math.isfinite(v) for v in msg.position):
            why = 'nan'
        if why:
            self.rejected[why] += 1
            if why != self.last_reject:
                self.get_logger().error(f'command rejected ({why}): keeping the previous one')
            else:
                self.get_logger().error(f'command rejected ({why}): keeping the previous one', throttle_duration_sec=1.0)
            self.last_reject = why
            return
        self.last_reject = None
        if self.cmd is None or self.cmd_state != 'ok':
            self.yaw_ref = rot_to_euler_zyx(quat_to_rot(self.x[6:10]))[2]
        if not self.armed:
            self.armed = True
            self.get_logger().info('first command: armed, flying')
        self.cmd = tuple(float(v) for v in msg.position)
        now_s = monotonic_s()
        if self.learn_hover and self.last_cmd_s is not None:
            # low-pass of the commanded thrust, weighted by the time since the previous command, that time at most
            # FAILSAFE_HOVER_GAP_S: after a stall or a lost burst one command must not become the estimate
            dt = min(now_s - self.last_cmd_s, FAILSAFE_HOVER_GAP_S)
            self.failsafe += (dt / FAILSAFE_HOVER_TAU_S) * (self.cmd[3] - self.failsafe)
        self.last_cmd_s = now_s
        self.cmd_age.reset()
        self.z_hold = None
        self.cmd_state = 'ok'

    def command_to_apply(self, now_ns):
        if self.cmd is None:
            return None
        if self.cmd_age.expired(monotonic_s()):
            if self.cmd_state != 'stale':
                self.rejected['stale'] += 1
                self.cmd_state = 'stale'
                self.z_hold = float(self.x[2])
                self.get_logger().warn(f"no command for {self.p['cmd_timeout_s']} s: level attitude, failsafe "
                                       f'thrust {self.failsafe:.2f} N', throttle_duration_sec=1.0)
                self.report_now()
            return None
        return self.cmd

    def failsafe_thrust(self):
        """Level attitude, altitude hold around the learned hover thrust (see the module docstring)."""
        if self.z_hold is None:
            return self.failsafe
        x = self.x
        qw, qx, qy, qz = x[6:10]
        tilt_cos = max(1.0 - 2.0 * (qx * qx + qy * qy), 0.5)      # R_33 = cos roll cos pitch
        a = FAILSAFE_KP * (self.z_hold - x[2]) - FAILSAFE_KD * x[5]
        return min(max(self.failsafe * (1.0 + a / self.vehicle.g) / tilt_cos, 0.0), 2.0 * self.failsafe)

    # ------------------------------------------------------------------ physics
    def advance_to(self, now_ns):
        dt_total = min((now_ns - self.last_ns) * 1e-9, 0.5)
        if not self.armed:
            self.last_ns = now_ns          # held at the start state
            return
        if dt_total <= 0.0:
            return
        cmd = self.command_to_apply(now_ns)
        n = max(1, math.ceil(dt_total / self.h_max - 1e-9))
        h = dt_total / n
        t = (self.last_ns - self.t0_ns) * 1e-9
        for i in range(n):
            if cmd is None:
                roll, pitch, yaw_rate, thrust = 0.0, 0.0, 0.0, self.failsafe_thrust()
            else:
                roll, pitch, yaw_rate, thrust = cmd
            self.yaw_ref += yaw_rate * h
            n_sq = self.attitude.rotor_speeds_squared(self.x, roll, pitch, self.yaw_ref, yaw_rate, thrust)
            self.x = self.body.step(self.x, n_sq, self.wind + self.gusts(t + (i + 0.5) * h), h)
        self.last_ns = now_ns

    def step(self):
        start = monotonic_s()
        now_ns = self.now_ns()
        self.stats.tick_start(now_ns * 1e-9)
        self.advance_to(now_ns)
        self.publish_state(now_ns)
        self.stats.tick_end(monotonic_s() - start)

    def measured(self):
        """p, q, v_body as the odometry sensor reads them (models/sensors.PoseSensor)."""
        x = self.x
        q = x[6:10]
        return self.sensor.measure(x[0:3], q, quat_to_rot(q).T @ x[3:6])

    def publish_state(self, now_ns):
        self.delayed.append((now_ns, *self.measured()))
        if len(self.delayed) > self.p['odometry.delay_steps']:
            stamp_ns, pos, q, v_body = self.delayed.pop(0)
            o = self.odom
            o.header.stamp = ns_to_stamp(stamp_ns)
            pp, oo, tw = o.pose.pose.position, o.pose.pose.orientation, o.twist.twist
            pp.x, pp.y, pp.z = (float(v) for v in pos)
            oo.w, oo.x, oo.y, oo.z = (float(v) for v in q)
            tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in v_body)
            tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in self.x[10:13])
            self.pub_odom(o)
        d = self.dist_msg
        d.header.stamp = ns_to_stamp(now_ns)
        f = self.wind + self.gusts((now_ns - self.t0_ns) * 1e-9)
        d.wrench.force.x, d.wrench.force.y, d.wrench.force.z = (float(v) for v in f)
        d.wrench.torque.z = float(self.vehicle.mass)
        self.pub_dist(d)

    def health(self):
        level, msg, s = command_health(self.stats, self.rejected, self.cmd_state)
        s['motor_saturated'] = self.attitude.saturated
        s['armed'] = self.armed
        return level, msg, s


def main(args=None):
    run_node(MultirotorPlant, args)


if __name__ == '__main__':
    main()
