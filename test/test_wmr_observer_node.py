"""The wheeled robot's observer as its own node, and the controller using it (observer.mode: node), as real
processes over DDS fed by the test's probe. The observer node's estimates are its loop object's, bit for bit;
a bad odometry sample gets no estimate and the next good one restarts the observer; the controller controls
from the observer's estimate of the sample it uses, ignores a non-finite estimate, and stops (zero velocity,
'stale') once the observer goes silent for longer than odom_timeout_s."""
import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry

from ros_harness import NodeProcess, Probe, unique_domain_id
from dob_control_ros.nodes.common import ns_to_stamp, yaw_to_quaternion
from dob_control_ros.systems.wheeled_robot.interface import (CMD_VEL, LEADER_ODOM, MPC_STATUS, OBSERVER_ESTIMATE,
                                                             OBSERVER_STATUS, ROBOT_ODOM)
from dob_control_ros.systems.wheeled_robot.loops import ObserverSample, WmrObserverLoop, odom_to_xi

OBSERVER = 'dob_control_ros.systems.wheeled_robot.observer_node'
CONTROLLER = 'dob_control_ros.systems.wheeled_robot.drmpc_controller'


def odom_msg(stamp_ns, x, y, yaw, v=0.3, w=0.1, frame='odom'):
    m = Odometry()
    m.header.stamp = ns_to_stamp(stamp_ns)
    m.header.frame_id = frame
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    (m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
     m.pose.pose.orientation.w) = yaw_to_quaternion(yaw)
    m.twist.twist.linear.x, m.twist.twist.angular.z = v, w
    return m


def stamp_of(m):
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec


def test_observer_node_is_its_loop_bit_for_bit_and_restarts_after_a_bad_sample(tmp_path):
    domain = unique_domain_id()
    probe = Probe(domain)
    probe.subscribe(TwistStamped, OBSERVER_ESTIMATE, qos=200)
    probe.subscribe(DiagnosticArray, OBSERVER_STATUS, qos=200)
    pub = probe.node.create_publisher(Odometry, ROBOT_ODOM, 200)
    proc = NodeProcess(OBSERVER, domain, params={'observer.type': 'dob2'}, log_dir=tmp_path)
    try:
        assert probe.spin_until(lambda: pub.get_subscription_count() > 0, 30.0), proc.output()
        t0 = probe.node.get_clock().now().nanoseconds
        rng = np.random.default_rng(5)
        sent, xi = [], np.array([0.1, -0.2, 0.3])
        for k in range(40):
            v, w = rng.uniform(0.0, 0.5), rng.uniform(-1.0, 1.0)
            xi = xi + 0.05 * np.array([v * math.cos(xi[2]) + 0.2 * math.sin(k), v * math.sin(xi[2]), w])
            if k == 25:
                sent.append(odom_msg(t0 + k * 50_000_000, float('nan'), 0.0, 0.0))      # rejected
            else:
                sent.append(odom_msg(t0 + k * 50_000_000, *xi, v=v, w=w))
        for m in sent:
            pub.publish(m)
            probe.spin_for(0.01)
        assert probe.spin_until(lambda: len(probe.received[OBSERVER_ESTIMATE]) >= 39, 20.0), proc.output()
        got = {stamp_of(m): m.twist.linear.x for m in probe.received[OBSERVER_ESTIMATE]}
        assert stamp_of(sent[25]) not in got and len(got) == 39                # no estimate for the NaN sample
        status = {}
        for m in probe.received[OBSERVER_STATUS]:
            kv = {x.key: x.value for x in m.status[0].values}
            status[int(kv['odom_stamp_ns'])] = kv['event']
        assert status[stamp_of(sent[0])] == 'reset' and status[stamp_of(sent[26])] == 'reset'
        assert sum(e == 'reset' for e in status.values()) == 2
        loop = WmrObserverLoop('dob2', 0.05)
        restart = True
        for k, m in enumerate(sent):
            if k == 25:
                restart = True
                continue
            r = loop.step(ObserverSample(stamp_of(m), tuple(odom_to_xi(m)),
                                         (m.twist.twist.linear.x, m.twist.twist.angular.z), restart))
            restart = False
            assert got[stamp_of(m)] == r.d_hat, k                               # exact
        assert proc.stop() == 0
    finally:
        proc.stop()
        probe.close()


def test_controller_in_node_mode_uses_the_estimate_ignores_nan_and_stops_when_the_observer_is_silent(tmp_path):
    domain = unique_domain_id()
    probe = Probe(domain)
    probe.subscribe(TwistStamped, CMD_VEL)
    probe.subscribe(DiagnosticArray, MPC_STATUS)
    pub_odom = probe.node.create_publisher(Odometry, ROBOT_ODOM, 10)
    pub_leader = probe.node.create_publisher(Odometry, LEADER_ODOM, 10)
    pub_est = probe.node.create_publisher(TwistStamped, OBSERVER_ESTIMATE, 10)
    proc = NodeProcess(CONTROLLER, domain, params={'horizon_steps': 8, 'observer.mode': 'node',
                                                   'odom_timeout_s': 0.5}, log_dir=tmp_path)
    state = {'estimate': 0.123}

    def feed(answer=True):
        now = probe.node.get_clock().now().nanoseconds
        m = odom_msg(now, -0.3, -0.2, 0.1)
        pub_odom.publish(m)
        lead = odom_msg(now, 0.0, 0.0, 0.0)
        pub_leader.publish(lead)
        if answer:
            e = TwistStamped()
            e.header.stamp = m.header.stamp
            e.twist.linear.x = state['estimate']
            pub_est.publish(e)

    def last():
        return ({kv.key: kv.value for kv in probe.received[MPC_STATUS][-1].status[0].values}
                if probe.received[MPC_STATUS] else {})
    try:
        assert probe.spin_until(lambda: last().get('observer_event') == 'node', 30.0, every=feed), proc.output()
        assert float(last()['d_hat']) == 0.123
        state['estimate'] = float('nan')
        n0 = len(probe.received[MPC_STATUS])
        probe.spin_until(lambda: len(probe.received[MPC_STATUS]) > n0 + 4, 5.0, every=feed)
        assert all(math.isfinite(float(
            {kv.key: kv.value for kv in m.status[0].values}.get('d_hat', '0'))) for m in probe.received[MPC_STATUS])
        assert probe.spin_until(lambda: last().get('input_error') == 'stale', 5.0, every=feed), proc.output()
        cmd = probe.received[CMD_VEL][-1].twist
        assert (cmd.linear.x, cmd.angular.z) == (0.0, 0.0)
        state['estimate'] = 0.2                                                # the observer answers again
        assert probe.spin_until(lambda: last().get('observer_event') == 'node'
                                and float(last()['d_hat']) == 0.2, 10.0, every=feed)
        assert proc.stop() == 0
    finally:
        proc.stop()
        probe.close()
