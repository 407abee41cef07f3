"""Seed 004's model: the derived A and the seed's B (eq. 5), the zero-order hold, the modes that decide the
sample time, the load sizing. The model is checked against a second implementation written from the equations
of motion in absolute coordinates (not from our state-space assembly)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dob_control_ros.models.flexible_arm import (OUTPUT_MATRIX, FlexibleArmParams, LinearPlant, continuous_model,
                                                 discretise, flexible_modes, load_for_deflection, seed_input_matrix,
                                                 tip_angle)
from dob_control_ros.systems.flexible_arm.schema import PLANT_PARAMS, arm_from_params

DEFAULTS = {p.name: p.default for p in PLANT_PARAMS}
QUANSER = arm_from_params(DEFAULTS, 'arm')


def absolute_rhs(p, u, d):
    """The four bodies' equations of motion written out (hub 1, link 1, hub 2, link 2 absolute angles)."""
    M1, M2 = p.hub_inertia
    m1, m2 = p.link_inertia
    k1, k2 = p.stiffness
    c1, c2 = p.link_damping
    b1, b2 = p.joint_friction

    def f(_, z):
        th, om = z[:4], z[4:]
        x1, x2 = th[1] - th[0], th[3] - th[2]
        x1d, x2d, s2d = om[1] - om[0], om[3] - om[2], om[2] - om[1]
        t1, t2 = k1 * x1 + c1 * x1d, k2 * x2 + c2 * x2d
        acc = np.array([(u[0] + t1 - b1 * om[0]) / M1,
                        (-t1 - u[1] + b2 * s2d + d[0]) / m1,
                        (u[1] + t2 - b2 * s2d) / M2,
                        (-t2 + d[1]) / m2])
        return np.concatenate([om, acc])
    return f


def to_state(z):
    th, om = z[:4], z[4:]
    return np.array([th[1] - th[0], om[1] - om[0], th[0], om[0], th[3] - th[2], om[3] - om[2], th[2] - th[1], om[2] - om[1]])


@pytest.mark.parametrize('params', [QUANSER, FlexibleArmParams((0.3, 0.05), (0.7, 0.02), (12.0, 3.0), (0.1, 0.02), (0.5, 0.2))])
def test_input_matrix_is_the_seeds_and_the_model_matches_the_equations_of_motion(params):
    A, B, B_load = continuous_model(params)
    np.testing.assert_allclose(B, seed_input_matrix(params), rtol=1e-12, atol=1e-12)
    u, d = np.array([0.7, -0.2]), np.array([0.05, -0.03])
    z0 = np.array([0.1, 0.12, 0.3, 0.27, 0.5, -0.2, 0.1, 0.4])
    sol = solve_ivp(absolute_rhs(params, u, d), (0.0, 0.5), z0, rtol=1e-11, atol=1e-12)
    Ad, Bd, Bld = discretise(A, B, 0.5, B_load)
    np.testing.assert_allclose(Ad @ to_state(z0) + Bd @ u + Bld @ d, to_state(sol.y[:, -1]), rtol=1e-7, atol=1e-8)


def test_undamped_arm_conserves_energy_and_has_two_rigid_body_modes():
    p = FlexibleArmParams(QUANSER.hub_inertia, QUANSER.link_inertia, QUANSER.stiffness)
    A, _, _ = continuous_model(p)
    ev = np.linalg.eigvals(A)
    assert np.sum(np.abs(ev) < 1e-9) == 4 and np.linalg.matrix_rank(A) == 6     # two double integrators
    plant = LinearPlant(p, 1e-3, [0.02, 0.0, 0.0, 0.5, -0.01, 0.0, 0.0, -0.3])
    T = np.array([[1, 0, 0, 0], [1, 1, 0, 0], [1, 1, 1, 0], [1, 1, 1, 1]], float)
    J = np.array([p.hub_inertia[0], p.link_inertia[0], p.hub_inertia[1], p.link_inertia[1]])

    def energy(x):
        om = T @ np.array([x[3], x[1], x[7], x[5]])
        return 0.5 * J @ om ** 2 + 0.5 * (p.stiffness[0] * x[0] ** 2 + p.stiffness[1] * x[4] ** 2)
    e0 = energy(plant.x)
    for _ in range(3000):
        plant.step(np.zeros(2))
    assert abs(energy(plant.x) - e0) < 1e-9 * e0


def test_flexible_modes_put_the_seeds_sample_time_above_nyquist():
    """Quanser 2DSFL values: modes 4.70 and 9.20 Hz (hubs free). The seed's 0.1 s has its Nyquist frequency at
    5 Hz: the 9.2 Hz mode aliases; 0.02 s samples it 5.4 times per period."""
    modes = flexible_modes(continuous_model(QUANSER)[0])
    assert len(modes) == 2
    (f1, z1), (f2, z2) = modes
    assert f1 == pytest.approx(4.704, abs=0.01) and f2 == pytest.approx(9.203, abs=0.01)
    assert z1 == pytest.approx(0.0, abs=1e-9) and z2 == pytest.approx(0.361, abs=0.01)
    assert f2 > 0.5 / 0.1 and 0.5 / 0.02 > 2.5 * f2


def test_zero_order_hold_is_exact_for_held_inputs():
    A, B, _ = continuous_model(QUANSER)
    Ad, Bd = discretise(A, B, 0.02)
    u = np.array([0.3, -0.1])
    x0 = np.array([0.0, 0.1, 0.2, 0.0, 0.01, 0.0, -0.1, 0.3])
    sol = solve_ivp(lambda t, x: A @ x + B @ u, (0.0, 0.02), x0, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(Ad @ x0 + Bd @ u, sol.y[:, -1], atol=1e-10)
    with pytest.raises(ValueError, match='sample time'):
        discretise(A, B, 0.0)


def test_load_sized_for_the_seeds_deflection_holds_it_at_rest():
    """At rest under the load, with the motors holding (A x + B u + B_load d = 0, velocities 0), the links
    deflect by the seed's 0.001 rad (eq. 28)."""
    A, B, B_load = continuous_model(QUANSER)
    d = load_for_deflection(QUANSER, (0.001, 0.001))
    # unknowns: x1, x2, T1, T2 (s1, s2 arbitrary at rest: the joints are free)
    M = np.column_stack([A[:, 0], A[:, 4], B])
    sol = np.linalg.lstsq(M, -B_load @ d, rcond=None)[0]
    np.testing.assert_allclose(M @ sol, -B_load @ d, atol=1e-12)
    np.testing.assert_allclose(sol[:2], [0.001, 0.001], rtol=1e-9)


def test_output_and_tip_angle():
    x = np.arange(8.0)
    np.testing.assert_array_equal(OUTPUT_MATRIX @ x, [2.0, 6.0])
    assert tip_angle(x) == 2.0 + 0.0 + 6.0 + 4.0


def test_bad_parameters_are_refused_with_their_name():
    with pytest.raises(ValueError, match='stiffness must be > 0'):
        FlexibleArmParams((1.0, 1.0), (1.0, 1.0), (0.0, 1.0))
    with pytest.raises(ValueError, match='link_damping must be >= 0'):
        FlexibleArmParams((1.0, 1.0), (1.0, 1.0), (1.0, 1.0), (-0.1, 0.0))
    with pytest.raises(ValueError, match='hub_inertia must be 2 finite'):
        FlexibleArmParams((1.0, math.nan), (1.0, 1.0), (1.0, 1.0))
