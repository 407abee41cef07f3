"""models/linear.py: the matrix exponential (scaling and squaring, [13/13] Pade) against a 40-digit one, and
the zero-order hold both linear plants are discretised with (the flexible arm's, the multirotor's), and the
single-output pole placement of the wheeled robot's harmonic observer."""
import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm

from dob_control_ros.models.linear import expm, single_output_observer_gain, zero_order_hold
from dob_control_ros.observers.wmr_dob import harmonic_exosystem


def _cases():
    rng = np.random.default_rng(7)
    yield 'zero', np.zeros((3, 3))
    yield 'small', 1e-6 * rng.normal(size=(4, 4))
    yield 'unit', rng.normal(size=(6, 6))
    yield 'large (squared 8x)', 200.0 * rng.normal(size=(5, 5)) / 5.0
    yield 'nilpotent', np.triu(rng.normal(size=(5, 5)), 1)
    yield 'rotation', np.array([[0.0, -3.0], [3.0, 0.0]])
    from dob_control_ros.models.flexible_arm import continuous_model
    from dob_control_ros.systems.flexible_arm.schema import CONTROLLER_PARAMS, arm_from_params
    A, B, BL = continuous_model(arm_from_params({p.name: p.default for p in CONTROLLER_PARAMS}, 'model'))
    M = np.zeros((12, 12))
    M[:8, :8], M[:8, 8:10], M[:8, 10:] = A, B, BL
    yield 'flexible arm, 20 ms', M * 0.02
    yield 'flexible arm, 0.1 s', M * 0.1


@pytest.mark.parametrize('name, A', list(_cases()), ids=[n for n, _ in _cases()])
def test_expm_is_exp_to_round_off(name, A):
    """Against exp(A) in 40-digit arithmetic (mpmath), relative to its largest entry: measured 1.5e-14 in the
    'large' case (entries up to 1.6e38), at most 1.6e-15 elsewhere (the flexible arm at 0.1 s; with the scaling from
    ||A||_1 instead of the powers' norms it was 3.3e-13); limit 3e-14. scipy.linalg.expm is off by 9.8e-13 itself
    in the 'large' case, so the two agree within 2e-12."""
    import mpmath
    mpmath.mp.dps = 40
    E = mpmath.expm(mpmath.matrix(A.tolist()))
    exact = np.array([[float(E[i, j]) for j in range(A.shape[1])] for i in range(A.shape[0])])
    scale = max(1.0, float(np.max(np.abs(exact))))
    got = expm(A)
    assert np.max(np.abs(got - exact)) / scale < 3e-14, name
    assert np.max(np.abs(got - scipy_expm(A))) / scale < 2e-12, name


def test_expm_of_minus_a_is_its_inverse_and_rotations_stay_orthogonal():
    A = np.random.default_rng(3).normal(size=(6, 6))
    np.testing.assert_allclose(expm(A) @ expm(-A), np.eye(6), atol=1e-12)
    R = expm(np.array([[0.0, -1.2], [1.2, 0.0]]))
    np.testing.assert_allclose(R, [[np.cos(1.2), -np.sin(1.2)], [np.sin(1.2), np.cos(1.2)]], atol=1e-15)


def test_zero_order_hold_blocks_are_the_held_input_responses():
    """A double integrator held for dt: A_d = [[1, dt], [0, 1]], the input's block [dt^2/2, dt]; two input blocks
    come back in their order."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    Ad, (Bu, Bw) = zero_order_hold(A, [np.array([[0.0], [1.0]]), np.array([[1.0], [0.0]])], 0.1)
    np.testing.assert_allclose(Ad, [[1.0, 0.1], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(Bu, [[0.005], [0.1]], atol=1e-15)
    np.testing.assert_allclose(Bw, [[0.1], [0.0]], atol=1e-15)


@pytest.mark.parametrize('bad, text', [(np.zeros((2, 3)), 'square'), (np.array([[np.nan]]), 'non-finite')])
def test_expm_refuses_what_it_cannot_exponentiate(bad, text):
    with pytest.raises(ValueError, match=text):
        expm(bad)
    with pytest.raises(ValueError, match='sample time'):
        zero_order_hold(np.eye(2), [np.ones((2, 1))], 0.0)


def test_the_flexible_arm_plant_does_not_load_scipy_or_a_solver():
    """Issue 13's footprint: the flexible arm's plant steps a linear model, so its process need not hold
    scipy.linalg or the controllers' QP solver (measured by benchmarks/bench_node_footprint.py: 112 MiB with them,
    74 MiB without; a bare rclpy node is 62). The module and its plant loop, built in a fresh interpreter, load
    neither (with loops.py importing the MPC module again for its saturate, proxsuite and scipy are back)."""
    import subprocess
    import sys
    module = 'sim_nodes.flexible_arm_plant'
    build = ('from dob_control_ros.systems.flexible_arm.schema import PLANT_PARAMS, make_plant_loop\n'
             'make_plant_loop({q.name: q.default for q in PLANT_PARAMS})')
    code = (f'import sys\nimport {module}\n{build}\n'
            "bad = sorted({k.split('.')[0] for k in sys.modules if k.split('.')[0] in ('scipy', 'proxsuite', 'casadi')})\n"
            'print(bad)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '[]', out.stdout


def _ackermann_40_digits(A, c, poles):
    import mpmath
    with mpmath.workdps(40):
        n = A.shape[0]
        Am = mpmath.matrix(A.tolist())
        O = mpmath.matrix(n, n)
        row = mpmath.matrix(c.reshape(1, -1).tolist())
        for i in range(n):
            for j in range(n):
                O[i, j] = row[0, j]
            row = row * Am
        phi = mpmath.zeros(n, n)
        for a in np.poly(poles).real:
            phi = phi * Am + mpmath.mpf(float(a)) * mpmath.eye(n)
        e = mpmath.matrix([0] * (n - 1) + [1])
        return np.array([float(v) for v in phi * (mpmath.inverse(O) * e)])


@pytest.mark.parametrize('frequencies, poles', [
    ([1.0, 2.0], [-2.0, -2.5, -3.0, -3.5]),              # the seed's DOB2 (config/wmr_base.yaml)
    ([0.5, 1.0, 3.0], [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0]),
    ([2.0], [-1.0, -1.5]),
    ([1.0, 2.0], [-1 + 1j, -1 - 1j, -3.0, -4.0]),
    ([0.5, 1.0, 3.0, 100.0], [-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0, -8.0]),   # 200x apart: placed time-scaled
    ([1.0, 2.0, 3.0, 30.0], [-2.0, -3.0, -4.0, -5.0, -6.0, -7.0, -8.0, -9.0]),
])
def test_single_output_pole_placement_is_exact_and_is_scipys_gain(frequencies, poles):
    """The gain puts eig(W - L C) on the poles (1e-8; measured at most 5.8e-10), equals a 40-digit Ackermann formula
    (measured at most 3.5e-16 relative; scipy's place_poles is 2e-13 off on the seed's case and 1.6e-10 on
    [1, 2, 3, 30]: limit 1e-13) and scipy's gain, which is the same unique gain (limit 1e-9, scipy's own error
    above). Unscaled, the [0.5, 1, 3, 100] case was refused as unobservable (condition 4e14)."""
    from scipy.signal import place_poles
    W, C = harmonic_exosystem(frequencies)
    L = single_output_observer_gain(W, C, poles)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(W - np.outer(L, C))), np.sort_complex(poles),
                               atol=1e-8)
    scale = np.abs(L).max()
    assert np.abs(L - _ackermann_40_digits(W, C, poles)).max() <= 1e-13 * scale
    assert np.abs(L - place_poles(W.T, C.T, poles).gain_matrix.T.ravel()).max() <= 1e-9 * scale


def test_single_output_pole_placement_refuses_what_it_cannot_place():
    W, C = harmonic_exosystem([1.0, 2.0])
    with pytest.raises(ValueError, match='does not observe'):
        single_output_observer_gain(np.kron(np.eye(2), W[:2, :2]), C, [-1.0, -2.0, -3.0, -4.0])   # same frequency twice
    with pytest.raises(ValueError, match='4 finite poles'):
        single_output_observer_gain(W, C, [-1.0, -2.0])
    with pytest.raises(ValueError, match='conjugate pairs'):
        single_output_observer_gain(W, C, [-1 + 1j, -1 + 1j, -3.0, -4.0])
    with pytest.raises(ValueError, match='finite square'):
        single_output_observer_gain(W[:3], C, [-1.0, -2.0, -3.0, -4.0])


def test_the_wheeled_robot_controller_does_not_load_scipy():
    """Issue 13's footprint: the DRMPC controller placed its harmonic observer's poles with scipy.signal, 70 of
    its 169 MiB (benchmarks/bench_node_footprint.py wmr_dob2_harmonic_n80). Its module and its observer loop,
    built in a fresh interpreter from the scenario's observer, load no scipy (with place_poles back in wmr_dob.py,
    this fails)."""
    import subprocess
    import sys
    code = ('import sys\nimport dob_control_ros.systems.wheeled_robot.drmpc_controller\n'
            'from dob_control_ros.systems.wheeled_robot.loops import WmrObserverLoop\n'
            "WmrObserverLoop('dob2', 0.05, 1.0, [1.0, 2.0], [-2.0, -2.5, -3.0, -3.5])\n"
            "print(sorted({k.split('.')[0] for k in sys.modules if k.split('.')[0] == 'scipy'}))")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '[]', out.stdout
