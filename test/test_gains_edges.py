"""controllers/gains.per_joint, the one validator of every controller's per-joint gains and limits: what it accepts,
what it refuses and how its refusal reads (a node prints it as the reason it will not start)."""
import math

import numpy as np
import pytest

from dob_control_ros.controllers.gains import per_joint


def test_a_scalar_is_every_joint_and_n_values_are_kept():
    np.testing.assert_array_equal(per_joint(2.5, 3, 'K'), [2.5, 2.5, 2.5])
    out = per_joint([1, 2, 3], 3, 'K')                       # integers become float gains
    assert out.dtype == np.float64 and out.tolist() == [1.0, 2.0, 3.0]


def test_the_result_is_a_copy():
    given = np.array([1.0, 2.0])
    out = per_joint(given, 2, 'K')
    out[0] = 99.0
    assert given[0] == 1.0


def test_wrong_size_names_the_gain_and_both_counts():
    with pytest.raises(ValueError, match=r'^K_p has 2 values, the model has 3 joints$'):
        per_joint([1.0, 2.0], 3, 'K_p')


@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf, [1.0, 0.0], [1.0, -0.5], [1.0, math.nan]])
def test_positive_finite_by_default(value):
    with pytest.raises(ValueError, match=r'^K_d must be > 0 per joint, got '):
        per_joint(value, 2, 'K_d')


def test_allow_zero_and_allow_inf():
    np.testing.assert_array_equal(per_joint([0.0, 1.0], 2, 'D', allow_zero=True), [0.0, 1.0])
    with pytest.raises(ValueError, match=r'^D must be >= 0 per joint, got '):
        per_joint([-1e-9, 1.0], 2, 'D', allow_zero=True)
    np.testing.assert_array_equal(per_joint([math.inf, 2.0], 2, 'limit', allow_inf=True), [math.inf, 2.0])
    with pytest.raises(ValueError, match=r'^limit must be > 0 per joint \(inf = none\), got \[nan'):
        per_joint([math.nan, 2.0], 2, 'limit', allow_inf=True)
    with pytest.raises(ValueError, match=r'^limit must be > 0 per joint \(inf = none\), got '):
        per_joint([0.0, 2.0], 2, 'limit', allow_inf=True)
    with pytest.raises(ValueError, match=r'^limit must be >= 0 per joint \(inf = none\), got '):
        per_joint([-1.0, 2.0], 2, 'limit', allow_zero=True, allow_inf=True)
    np.testing.assert_array_equal(per_joint([0.0, math.inf], 2, 'limit', allow_zero=True, allow_inf=True),
                                  [0.0, math.inf])
