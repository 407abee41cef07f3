"""The teleoperation step contract (systems/euler_lagrange/loops.py), without ROS: the sample reader the nodes
and the re-run share, the lockstep pairing, the side's step and the NDOB alone. The embedded NDOB and the
observer node must give the same command bit for bit, which the node-mode scenario relies on."""
import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from dob_control_ros.controllers.teleop import FourChannelSide
from dob_control_ros.models.el import TwoLinkPlanarArm
from dob_control_ros.systems.euler_lagrange.loops import (LockstepPairing, TeleopObserverLoop, TeleopSample,
                                                          TeleopSideLoop, teleop_sample)

PERIOD_NS = 4_000_000


def side(role='master', **kw):
    return FourChannelSide(TwoLinkPlanarArm(2.82, 2.36, 0.62, 0.56), role, 50.0, 50.0, 1.0, 1.0, 50.0, **kw)


def stamp(ns):
    return NS(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def msgs(ns, q=(0.5, 0.8), qd=(0.1, -0.2), effort=(1.0, 2.0), acc=(0.3, 0.4), x=(0.6, 0.3), fh=(1.5, -0.5),
         fe_sensor=(0.25, 0.75)):
    js = NS(header=NS(stamp=stamp(ns)), position=list(q), velocity=list(qd), effort=list(effort))
    pt = NS(transforms=[NS(translation=NS(x=x[0], y=x[1], z=0.0))], velocities=[NS(linear=NS(x=0.01, y=0.02, z=0.0))],
            accelerations=[NS(linear=NS(x=0.1, y=0.2, z=0.0))])
    wrench = lambda f: NS(header=NS(stamp=stamp(ns)), wrench=NS(force=NS(x=f[0], y=f[1], z=0.0)))  # noqa: E731
    return js, list(acc), NS(points=[pt]), wrench(fh), wrench(fe_sensor)


def test_teleop_sample_reads_the_messages_with_the_slave_sensor_sign():
    why, s = teleop_sample(2, *msgs(5_000_000_123))
    assert why is None and s.stamp_ns == 5_000_000_123
    assert s.q.tolist() == [0.5, 0.8] and s.tau_applied.tolist() == [1.0, 2.0] and s.qdd.tolist() == [0.3, 0.4]
    assert s.other_x.tolist() == [0.6, 0.3] and s.other_xd.tolist() == [0.01, 0.02]
    assert s.other_xdd.tolist() == [0.1, 0.2] and s.f_h.tolist() == [1.5, -0.5]
    assert s.f_e.tolist() == [-0.25, -0.75]            # the slave's sensor reads -f_e (seed 003 (52))
    assert s.f_hat is None


@pytest.mark.parametrize('break_it, why', [
    (lambda m: m[0].position.append(0.0), 'size'),
    (lambda m: m[1].pop(), 'size'),
    (lambda m: m[2].points.clear(), 'size'),
    (lambda m: m[0].velocity.__setitem__(1, math.nan), 'nan'),
    (lambda m: setattr(m[3].wrench.force, 'x', math.inf), 'nan'),
    (lambda m: setattr(m[2].points[0].accelerations[0].linear, 'y', math.nan), 'nan'),
], ids=['q3', 'acc1', 'no_channel_point', 'qd_nan', 'fh_inf', 'channel_nan'])
def test_teleop_sample_refuses_wrong_sized_and_non_finite_messages(break_it, why):
    m = msgs(1)
    break_it(m)
    got, sample = teleop_sample(2, *m)
    assert got == why and ((sample is None) == (why == 'size'))


def test_teleop_sample_reads_the_observer_nodes_estimate_and_refuses_a_nan_one():
    m = msgs(1)
    est = NS(header=NS(stamp=stamp(1)), wrench=NS(force=NS(x=0.5, y=-0.25, z=0.0)))
    assert teleop_sample(2, *m, est)[1].f_hat.tolist() == [0.5, -0.25]
    est.wrench.force.y = math.nan
    assert teleop_sample(2, *m, est)[0] == 'nan'


def test_lockstep_pairing_steps_sample_k_with_the_other_sides_sample_k_minus_1():
    p = LockstepPairing(PERIOD_NS, keep=3)
    t0 = 1000 * 10 ** 9
    for k in range(2):
        for stream in LockstepPairing.OWN:
            p.add(stream, t0 + k * PERIOD_NS, f'{stream}{k}')
    assert p.next_complete() == t0 and p.start_ns == t0
    assert p.other_of(t0) is None                   # nothing from the other side yet
    p.add('channel', t0, 'ch0')
    p.add('other_wrench', t0, 'fo0')
    assert p.other_of(t0) == ('ch0', 'fo0')          # the held start state pairs with the other's start state
    p.done_ns = t0
    assert p.next_complete() == t0 + PERIOD_NS
    assert p.other_of(t0 + PERIOD_NS) == ('ch0', 'fo0')      # one period of channel delay
    for k in range(2, 6):
        p.add('state', t0 + k * PERIOD_NS, k)
    assert sorted(p.streams['state']) == [t0 + k * PERIOD_NS for k in (3, 4, 5)]    # keeps the newest 3
    q = LockstepPairing(PERIOD_NS, extra_own=('estimate',))
    for stream in LockstepPairing.OWN:
        q.add(stream, t0, 1)
    assert q.next_complete(LockstepPairing.OWN) == t0 and q.next_complete() is None   # waits for the estimate


def _trajectory(role, steps=60):
    """Samples of a smooth made-up motion (the loops only need consistent numbers, not a plant)."""
    out = []
    for k in range(steps):
        t = k * 0.004
        q = np.array([0.5 + 0.1 * math.sin(2 * t), 0.8 + 0.2 * math.cos(3 * t)])
        qd = np.array([0.2 * math.cos(2 * t), -0.6 * math.sin(3 * t)])
        qdd = np.array([-0.4 * math.sin(2 * t), -1.8 * math.cos(3 * t)])
        other = np.array([0.6 + 0.01 * math.sin(t), 0.3])
        out.append(TeleopSample(10 ** 12 + k * PERIOD_NS, q, qd, qdd, np.array([1.0 + t, -2.0 * t]), other,
                                np.array([0.01, 0.0]), np.array([0.0, 0.1]), np.array([1.0, 0.5 * t]),
                                np.array([-0.2, 0.1])))
    return out


@pytest.mark.parametrize('role', ['master', 'slave'])
def test_the_observer_node_and_the_embedded_ndob_give_the_same_commands_bit_for_bit(role):
    embedded = TeleopSideLoop(side(role), [5.0, 5.0], 0.004)
    observer = TeleopObserverLoop(side(role))
    external = TeleopSideLoop(side(role), [5.0, 5.0], 0.004, external_observer=True)
    events = []
    for s in _trajectory(role):
        a = embedded.step(s)
        est = observer.step(s)
        b = external.step(TeleopSample(**{**s.__dict__, 'f_hat': est.f_hat}))
        events.append(a.event)
        assert np.array_equal(a.tau, b.tau) and np.array_equal(a.f_hat, est.f_hat) and np.array_equal(a.f_hat, b.f_hat)
    assert events[0] == 'first' and set(events[1:]) == {'advance'}
    assert np.max(np.abs(a.f_hat)) > 0.1          # the NDOB moved: the comparison is not of zeros


def test_the_same_sample_again_holds_the_ndob_and_a_singular_jacobian_damps():
    loop = TeleopSideLoop(side(), [5.0, 5.0], 0.004)
    s0, s1 = _trajectory('master', 2)
    loop.step(s0)
    a = loop.step(s1)
    b = loop.step(s1)
    assert a.event == 'advance' and b.event == 'hold' and np.array_equal(a.f_hat, b.f_hat)
    singular = TeleopSample(**{**s1.__dict__, 'stamp_ns': s1.stamp_ns + PERIOD_NS, 'q': np.array([0.0, 0.0])})
    c = loop.step(singular)          # q = 0: J is exactly singular (q2 = 0), J^-T tau does not exist
    assert c.event == 'failed' and 'singular' in c.error.lower()
    assert np.allclose(c.tau, -5.0 * singular.qd) and np.all(np.isnan(c.f_hat))
    assert TeleopObserverLoop(side()).step(singular).event == 'first'
