"""The wheeled robot's observer loop (systems/wheeled_robot/loops.py): the step contract the controller node,
the observer node and the offline re-run share. Checked against the observer driven by hand (bit for bit),
for continuity across a restart, and for the frozen sample/result types."""
import dataclasses

import numpy as np
import pytest

from dob_control_ros.observers.wmr_dob import make_wmr_observer
from dob_control_ros.systems.wheeled_robot.loops import ObserverSample, WmrObserverLoop

DT_NS = 50_000_000


def samples(n=40, seed=3):
    rng = np.random.default_rng(seed)
    xi, out = np.array([0.1, -0.2, 0.3]), []
    for k in range(n):
        u = rng.uniform([-0.5, -1.0], [0.5, 1.0])
        xi = xi + 0.05 * np.array([u[0] * np.cos(xi[2]) + 0.2, u[0] * np.sin(xi[2]), u[1]])
        out.append((k * DT_NS + (7_000_000 if k == 20 else 0), xi.copy(), tuple(u)))  # one late sample
    return out


@pytest.mark.parametrize('kind', ['dob1', 'dob2', 'none'])
def test_loop_is_the_observer_driven_by_hand_bit_for_bit(kind):
    loop = WmrObserverLoop(kind, 0.05)
    obs = make_wmr_observer(kind, 0.05)
    prev = None
    for i, (stamp, xi, u) in enumerate(samples()):
        res = loop.step(ObserverSample(stamp, tuple(xi), u, restart=i == 0))
        if prev is None:
            obs.reset(xi, None)
        else:
            obs.advance(prev[1], u, (stamp - prev[0]) * 1e-9, xi)
        assert res.d_hat == float(obs.estimate(xi))                           # exact: same operations
        assert res.event == ('reset' if i == 0 else 'advance')
        assert res.dt == (0.0 if i == 0 else (stamp - prev[0]) * 1e-9)
        prev = (stamp, xi, u)


@pytest.mark.parametrize('kind', ['dob1', 'dob2'])
def test_a_restart_continues_from_the_last_estimate(kind):
    loop = WmrObserverLoop(kind, 0.05)
    seq = samples()
    for i, (stamp, xi, u) in enumerate(seq[:30]):
        last = loop.step(ObserverSample(stamp, tuple(xi), u, restart=i == 0))
    assert abs(last.d_hat) > 1e-3                     # the observer has moved off zero
    stamp, xi, u = seq[30]
    again = loop.step(ObserverSample(stamp + 10 * DT_NS, tuple(seq[29][1]), None, restart=True))
    assert again.event == 'reset' and again.dt == 0.0
    assert again.d_hat == pytest.approx(last.d_hat, abs=1e-12)


def test_samples_and_results_are_frozen():
    res = WmrObserverLoop('dob1', 0.05).step(ObserverSample(0, (0.0, 0.0, 0.0), None, True))
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.d_hat = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        ObserverSample(0, (0.0, 0.0, 0.0), None).restart = False


def test_bad_parameters_are_refused_at_construction():
    with pytest.raises(ValueError):
        WmrObserverLoop('dob1', 0.05, dob1_gain=100.0)                    # >= 2/delta
    with pytest.raises(ValueError):
        WmrObserverLoop('dob3', 0.05)
