"""nodes/common.AnswerWait: a lockstep plant's wait for its controller's answer, counted in the plant's own running
time. A stall of the plant's process (or of the whole machine) must not count as the controller's silence; a silent
controller must still be caught after the time-out. The node-level behaviour (a real plant process frozen with
SIGSTOP while its answer arrives) is test_arm_nodes.test_plant_lockstep_own_stall_is_not_a_silent_controller."""
import pytest

from dob_control_ros.nodes.common import AnswerWait


def test_a_silent_peer_times_out_after_the_timeout_of_regular_checks():
    w = AnswerWait(0.2)
    times = [k * 0.004 for k in range(100)]          # checks every plant period (4 ms)
    fired = [t for t in times if w.expired(t)]
    assert fired and fired[0] == pytest.approx(0.204)  # the first check past 0.2 s of counted wait
    assert w.waiting


def test_an_own_stall_counts_at_most_a_quarter_of_the_timeout():
    w = AnswerWait(2.0)
    assert w.max_gap_s == pytest.approx(0.1)          # min(0.1 s, timeout / 4)
    assert not w.expired(0.0)
    assert not w.expired(0.05)
    assert not w.expired(3.0)                          # the process slept 2.95 s: counted 0.1 s
    assert w.waited_s == pytest.approx(0.15)
    # after the stall, four more checks 4 ms apart cannot reach the time-out: the queued answer gets its turn
    assert not any(w.expired(3.0 + 0.004 * k) for k in range(1, 5))
    assert AnswerWait(0.2).max_gap_s == pytest.approx(0.05)


def test_reset_starts_a_new_wait_and_zero_timeout_never_fires():
    w = AnswerWait(0.2)
    w.expired(0.0)
    w.expired(0.1)
    w.reset()
    assert not w.waiting
    assert not w.expired(10.0) and w.waited_s == 0.0   # the first check of a wait only starts it
    assert not w.expired(10.1)
    off = AnswerWait(0.0)
    assert not any(off.expired(k * 0.01) for k in range(1000))
    assert not w.expired(9.0)                           # a clock going back counts nothing
