"""nodes/common.LoopStats: the loop figures every node reports in /diagnostics and its exit report. A node that
steps a held sample again and again (a lockstep plant repeating its start state) sees zero periods: the summary
must still be a summary (it once raised ZeroDivisionError and took the EL observer node down in a test run)."""
import pytest

from dob_control_ros.nodes.common import LoopStats


def test_periods_rate_and_deadline_misses():
    s = LoopStats(0.01)
    for k, t in enumerate([0.0, 0.01, 0.02, 0.05, 0.06]):
        s.tick_start(t)
        s.tick_end(0.002 if k != 2 else 0.02)
    out = s.summary()
    assert out['ticks'] == 5 and out['rate_hz'] == pytest.approx(4 / 0.06)
    assert out['period_max_ms'] == pytest.approx(30.0) and out['deadline_misses'] == 2   # one late, one too long


def test_zero_periods_give_no_rate_instead_of_raising():
    s = LoopStats(0.001)
    for _ in range(3):
        s.tick_start(1000.0)
        s.tick_end(1e-4)
    out = s.summary()
    assert out['rate_hz'] is None and out['period_max_ms'] == 0.0 and out['ticks'] == 3
