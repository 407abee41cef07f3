"""Edges of the seed-000 observers (observers/wmr_dob.py) that the derivation tests do not reach: refusals and their
messages (a node prints them as the reason it will not start), boundaries of the accepted ranges, the directly
given DOB2 gain, the state before the first reset. Written against surviving mutants (tools/mutation_score.py)."""
import math

import numpy as np
import pytest

from dob_control_ros.observers.wmr_dob import (HarmonicDisturbanceObserver, UnknownDisturbanceObserver, _s_and_grad,
                                               harmonic_exosystem, make_wmr_observer)

XI = np.array([1.2, -0.7, 0.4])
POLES = [-2.0, -2.5, -3.0, -3.5]


def test_dob1_refuses_a_non_positive_sample_time_and_accepts_any_gain_in_the_open_range():
    with pytest.raises(ValueError, match=r'^sample_time must be > 0, got 0'):
        UnknownDisturbanceObserver(10.0, 0.0)
    assert UnknownDisturbanceObserver(0.5, 0.05).gain == 0.5            # (0, 2/delta): below 1 is allowed too
    assert UnknownDisturbanceObserver(0.5, 0.05).discrete_pole == pytest.approx(0.975)


def test_dob1_before_any_reset_estimates_l1_s():
    """z starts at 0, so an observer used before reset() estimates L1 s(xi) (the node always resets first)."""
    obs = UnknownDisturbanceObserver(10.0, 0.05)
    assert obs.state().tolist() == [0.0]
    assert obs.estimate(XI) == pytest.approx(10.0 * _s_and_grad(XI)[0], abs=1e-15)


@pytest.mark.parametrize('freqs', [[], [1.0, 0.0], [0.0], [1.0, -2.0], [1.0, math.inf], [math.nan]])
def test_exosystem_refuses_empty_zero_negative_and_non_finite_frequencies(freqs):
    with pytest.raises(ValueError, match=r'^harmonic frequencies must be finite and > 0, got \['):
        harmonic_exosystem(freqs)


def test_exosystem_of_one_frequency():
    W, C = harmonic_exosystem([3.0])
    np.testing.assert_array_equal(W, [[0.0, 3.0], [-3.0, 0.0]])
    np.testing.assert_array_equal(C, [[1.0, 0.0]])
    with pytest.raises(ValueError, match='^harmonic frequencies must be distinct'):
        harmonic_exosystem([2.0, 2.0])


def test_dob2_refusals_name_the_problem():
    with pytest.raises(ValueError, match=r'^sample_time must be > 0, got 0'):
        HarmonicDisturbanceObserver([1.0, 2.0], 0.0, poles=POLES)
    for kw in (dict(), dict(poles=POLES, gain=np.ones(4))):
        with pytest.raises(ValueError, match='^give exactly one of dob2 poles or dob2 gain$'):
            HarmonicDisturbanceObserver([1.0, 2.0], 0.05, **kw)
    # positive, zero, small positive (0.5) and repeated poles
    for poles in ([2.0, -2.5, -3.0, -3.5], [0.0, -2.5, -3.0, -3.5], [0.5, -2.5, -3.0, -3.5], [-2.0, -2.0, -3.0, -3.5]):
        with pytest.raises(ValueError, match=r'^dob2 poles must be distinct and < 0, got \['):
            HarmonicDisturbanceObserver([1.0, 2.0], 0.05, poles=poles)


def test_dob2_with_the_gain_given_directly_equals_the_placed_one():
    """gain= (the L2 vector itself) must build the same observer as the poles it was placed for."""
    placed = HarmonicDisturbanceObserver([1.0, 2.0], 0.05, poles=POLES)
    given = HarmonicDisturbanceObserver([1.0, 2.0], 0.05, gain=list(placed.L))
    np.testing.assert_array_equal(given.L, placed.L)
    assert given.L.shape == (4,)
    np.testing.assert_array_equal(given.error_matrix, placed.error_matrix)
    for obs in (placed, given):
        obs.reset(XI, None)
        obs.advance(XI, [0.3, 0.1], 0.05, XI + [0.01, 0.0, 0.0])
    assert given.estimate(XI) == placed.estimate(XI)
    with pytest.raises(ValueError):                                   # 4 values for 2 frequencies
        HarmonicDisturbanceObserver([1.0, 2.0], 0.05, gain=[1.0, 2.0])


def test_make_wmr_observer_builds_each_kind_with_its_parameters_and_names_the_choices():
    dob1 = make_wmr_observer('dob1', 0.05, dob1_gain=7.0)
    assert isinstance(dob1, UnknownDisturbanceObserver) and dob1.gain == 7.0 and dob1.sample_time == 0.05
    dob2 = make_wmr_observer('dob2', 0.05, dob2_frequencies=(1.5,), dob2_poles=(-1.0, -2.0))
    assert isinstance(dob2, HarmonicDisturbanceObserver) and dob2.W.shape == (2, 2)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(dob2.W - np.outer(dob2.L, dob2.C)).real), [-2.0, -1.0])
    with pytest.raises(ValueError, match=r"^observer type must be one of \('none', 'dob1', 'dob2'\), got 'dob3'$"):
        make_wmr_observer('dob3', 0.05)
