"""Simulated flexible two-link manipulator (seed 004): the continuous linear model of models/flexible_arm.py,
integrated exactly (zero-order hold) in substep_s steps, in lockstep with its controller on simulated time.
The physics is loops.PlantLoop (the in-process sweeps step the same object); this node is its glue.

Per control period: publish the sample of time t_k (/flex/joint_states: the measured joint angles, with noise at
noise.snr_db, and the torques applied over the period that ended at t_k; /flex/state: the true state and the
load), wait for the command answering t_k (/flex/command, stamp = t_k), apply it over [t_k, t_k+1) and publish
the next sample. The physics therefore do not depend on the machine's speed: repeated runs are identical. A
command with other names, a wrong size or a non-finite value is refused (counted; the plant waits on); no
answer within cmd_timeout_s of wall clock: zero torque over the period (counted, diagnostics WARN). A command
beyond torque_limit is clipped (counted). The true load (load.deflection, from load.start_s) lives here only.

It starts once /flex/joint_states and /flex/state have activation_subscribers readers together and the command
has a publisher, and stops at sim_duration_s (printing the mark the runner ends the run on).
"""
import time

import numpy as np
from sensor_msgs.msg import JointState

from dob_control_ros.models.flexible_arm import STATE_NAMES
from dob_control_ros.nodes.common import (LATCHED_DEPTH, SIM_DONE_MARK, AnswerWait, DobNode, LoopStats,
                                          declare_parameters, monotonic_s, ns_to_stamp, reliable_qos, run_node,
                                          stamp_to_ns)
from dob_control_ros.systems.flexible_arm import interface as iface
from dob_control_ros.systems.flexible_arm.schema import PLANT_PARAMS, make_plant_loop
from dob_control_ros import diagnostics_keys as dk

# /diagnostics keys (dob_control_ros/diagnostics_keys.py; written into docs/nodes/ by docgen)
DIAGNOSTICS = (
    *dk.LOOP, *dk.REJECTED, *dk.COMMAND, ('samples', 'samples published'),
    ('command_timeouts', 'periods without an answer within cmd_timeout_s (zero torque applied)'),
    ('commands_clipped', 'commands clipped at the torque limit'))


class FlexibleArmPlant(DobNode):
    activation_wait_s = 20.0

    def __init__(self):
        super().__init__('flexible_arm_plant')
        p = self.p = declare_parameters(self, PLANT_PARAMS)
        self.loop = make_plant_loop(p)
        self.answers = {}                # stamp answered -> torque
        self.answer_wait = AnswerWait(p['cmd_timeout_s'])   # its own running time: a stall is not silence
        self.done = False
        self.rejected = {'names': 0, 'size': 0, 'nan': 0, 'future': 0}
        self.commands_received = 0      # every command callback (a fault relay's deliveries)
        self.timeouts = 0
        self.cmd_state = 'waiting'       # 'ok' once answers come, 'stale' after a time-out (zero torque)
        self.clipped = 0
        self.stats = LoopStats(p['control_period'])
        qos = reliable_qos(LATCHED_DEPTH, latched_history=True)
        self.pub_js = self.create_counted_publisher(JointState, iface.JOINT_STATES, qos)
        self.pub_state = self.create_counted_publisher(JointState, iface.STATE, qos)
        self.js = JointState(name=list(iface.JOINT_NAMES))
        self.st = JointState(name=list(STATE_NAMES))
        self.create_subscription(JointState, iface.COMMAND, self.on_cmd, reliable_qos(LATCHED_DEPTH, latched_history=True))

    def all_publishers_matched(self):
        readers = sum(pub.get_subscription_count() for pub in self._publishers_for_ack
                      if pub.topic_name in (iface.JOINT_STATES, iface.STATE))
        return (readers >= self.p['activation_subscribers'] and self.count_publishers(iface.COMMAND) >= 1
                and super().all_publishers_matched())

    def activate(self):
        self.publish_sample()
        lp = self.loop
        self.get_logger().info(f"plant up: period {self.p['control_period']} s in {lp.substeps} exact substeps, "
                               f"noise sigma {lp.sigma:.3g} rad, encoder step {lp.sensor.step.tolist()} rad, delay "
                               f"{lp.sensor.spec.delay_samples} samples, load {lp.load.tolist()} N m")

    def run(self, executor, stop):
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.01)
            if self.done:
                continue
            stamp = self.loop.k * self.loop.period_ns
            if stamp in self.answers:
                self.cmd_state = 'ok'
                self.advance(self.answers.pop(stamp))
            elif self.answer_wait.expired(time.monotonic()):
                self.timeouts += 1
                self.cmd_state = 'stale'
                self.get_logger().warn(f'no answer to sample {self.loop.k} within cmd_timeout_s: zero torque',
                                       throttle_duration_sec=1.0)
                self.advance(np.zeros(2))
                self.report_now()

    # ---------------------------------------------------------------- inputs
    def on_cmd(self, msg):
        self.commands_received += 1
        if msg.name and tuple(msg.name) != iface.JOINT_NAMES:
            self.rejected['names'] += 1
            self.get_logger().error(f'command for {list(msg.name)} refused (joints {list(iface.JOINT_NAMES)})',
                                    throttle_duration_sec=1.0)
            return
        if len(msg.effort) != 2:
            self.rejected['size'] += 1
            self.get_logger().error(f'command with {len(msg.effort)} efforts refused (2 joints)', throttle_duration_sec=1.0)
            return
        tau = np.asarray(msg.effort, dtype=float)
        if not np.all(np.isfinite(tau)):
            self.rejected['nan'] += 1
            self.get_logger().error('non-finite command refused', throttle_duration_sec=1.0)
            return
        s = stamp_to_ns(msg.header.stamp)
        current = self.loop.k * self.loop.period_ns
        if s > current:
            # it answers a sample not published yet: kept, it would be applied then, without the controller
            self.rejected['future'] += 1
            self.get_logger().error(f'command stamped {(s - current) * 1e-9:.3g} s after the newest sample refused',
                                    throttle_duration_sec=1.0)
        elif s == current:                                # older: a late duplicate of a sample already stepped
            self.answers[s] = tau

    # ---------------------------------------------------------------- physics
    def advance(self, tau):
        start = monotonic_s()
        self.clipped += self.loop.advance(tau)
        self.publish_sample()
        self.stats.tick_end(monotonic_s() - start)
        duration = self.p['sim_duration_s']
        if duration > 0.0 and self.loop.k * self.loop.period >= duration - 1e-9:
            self.done = True
            print(f'{SIM_DONE_MARK} {self.get_name()} at {duration:g} s', flush=True)

    def publish_sample(self):
        self.stats.tick_start(time.monotonic())
        smp = self.loop.sample()
        stamp = ns_to_stamp(smp.stamp_ns)
        self.js.header.stamp = stamp
        self.js.position = [float(v) for v in smp.y]
        self.js.effort = [float(v) for v in smp.u_applied]
        self.st.header.stamp = stamp
        self.st.position = [float(v) for v in smp.x]
        self.st.effort = [float(smp.load[0]), float(smp.load[1])] + [0.0] * 6
        self.pub_state(self.st)
        self.pub_js(self.js)
        self.answer_wait.reset()

    def health(self):
        s = self.stats.summary()
        s.update({f'rejected_{k}': v for k, v in self.rejected.items()})
        s.update({'samples': self.loop.k, 'command_timeouts': self.timeouts, 'commands_clipped': self.clipped,
                  'command': self.cmd_state})
        if self.timeouts:
            return 1, f'{self.timeouts} periods without an answer (zero torque)', s
        return 0, 'stepping' if not self.done else 'simulated duration reached', s


def main(args=None):
    run_node(FlexibleArmPlant, args)


if __name__ == '__main__':
    main()
