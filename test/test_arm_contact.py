"""Seed 001 arm pieces without ROS: the compliant half-space contact (models/contact.py), the contact
point kinematics, armature and parametric perturbation of PinocchioModel, the URDF-based model set-up
from parameters (systems/*/schema.py), and the batched C-NRIC telemetry layout (interface.py)."""
import math
import os

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from dob_control_ros.systems.euler_lagrange import interface as iface
from dob_control_ros.systems.arm_cnric.schema import CNRIC_PARAMS, cnric_interval, cnric_timing
from dob_control_ros.systems.euler_lagrange.schema import PLANT_PARAMS, make_model
from dob_control_ros.models.contact import PlaneContact
from dob_control_ros.models.pinocchio_model import PinocchioModel, perturbed_inertias
from dob_control_ros.params import ParameterError

URDF = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'urdf', 'ur5_class_arm.urdf')
ARMATURE = [0.6, 0.6, 0.3, 0.1, 0.1, 0.1]
Q0 = np.array([0.0, -1.6, 1.6, -1.57, -1.57, 0.0])


# --------------------------------------------------------------------------- contact law
def test_plane_contact_force_law():
    c = PlaneContact([0.0, 0.0, 0.2], [0.0, 0.0, 2.0], stiffness=3000.0, damping=20.0)
    assert np.allclose(c.n, [0, 0, 1])                              # normal is normalised
    assert c.normal_force([0.1, 0.0, 0.25], np.zeros(3)) == 0.0    # outside
    f = c.force([0.3, -0.2, 0.19], np.zeros(3))                    # 1 cm in, at rest: k delta along n
    assert np.allclose(f, [0.0, 0.0, 30.0])
    # Moving further in (v . n < 0) the damper adds; moving out it subtracts, never below zero (no pull).
    assert c.normal_force([0, 0, 0.19], [0, 0, -0.5]) == pytest.approx(30.0 + 10.0)
    assert c.normal_force([0, 0, 0.19], [0, 0, 0.5]) == pytest.approx(20.0)
    assert c.normal_force([0, 0, 0.19], [0, 0, 5.0]) == 0.0
    # Tangential velocity adds nothing (frictionless).
    assert c.normal_force([0, 0, 0.19], [3.0, -2.0, 0.0]) == pytest.approx(30.0)


def test_plane_contact_breaks_above_crushing_force():
    egg = PlaneContact([0, 0, 0.2], [0, 0, 1], stiffness=3000.0, break_force=30.0)
    assert not egg.update_broken([0, 0, 0.191], np.zeros(3))      # 27 N: holds
    assert not egg.broken
    assert egg.update_broken([0, 0, 0.189], np.zeros(3))          # 33 N: breaks now
    assert egg.broken and np.all(egg.force([0, 0, 0.15], np.zeros(3)) == 0.0)
    assert not egg.update_broken([0, 0, 0.15], np.zeros(3))       # reported once


@pytest.mark.parametrize('kw', [dict(point=[0, 0], normal=[0, 0, 1], stiffness=1.0),
                                dict(point=[0, 0, 0], normal=[0, 0, 0], stiffness=1.0),
                                dict(point=[0, 0, 0], normal=[0, 0, 1], stiffness=0.0),
                                dict(point=[0, 0, 0], normal=[0, 0, 1], stiffness=1.0, damping=-1.0),
                                dict(point=[0, 0, 0], normal=[0, 0, 1], stiffness=1.0, break_force=0.0),
                                dict(point=[0, 0, math.nan], normal=[0, 0, 1], stiffness=1.0)])
def test_plane_contact_rejects_bad_parameters(kw):
    with pytest.raises(ValueError):
        PlaneContact(**kw)


# --------------------------------------------------------------------------- contact point kinematics
def test_point_state_jacobian_matches_finite_differences():
    m = PinocchioModel.from_urdf_file(URDF)
    fid = m.add_point_frame('finger', 'tool0', [0.0, 0.0, 0.05])
    rng = np.random.default_rng(3)
    q = Q0 + 0.2 * rng.standard_normal(6)
    qd = rng.standard_normal(6)
    p, v, jac = m.point_state(fid, q, qd)
    h = 1e-6
    num = np.column_stack([(m.point_state(fid, q + h * e, qd)[0] - m.point_state(fid, q - h * e, qd)[0]) / (2 * h)
                           for e in np.eye(6)])
    assert np.max(np.abs(num - jac)) < 1e-7
    assert np.allclose(v, jac @ qd, atol=1e-12)
    # The finger is 5 cm along the flange's z from tool0: with the tool pointing down at Q0, 5 cm lower.
    fid0 = m.add_point_frame('flange', 'tool0')
    assert np.allclose(m.point_state(fid0, Q0, qd)[0] - m.point_state(fid, Q0, qd)[0], [0, 0, 0.05], atol=2e-3)


def test_contact_torque_is_virtual_work_consistent():
    """J^T f is the generalized force of a point force: the power f . v equals (J^T f) . qd."""
    m = PinocchioModel.from_urdf_file(URDF)
    fid = m.add_point_frame('finger', 'tool0', [0.0, 0.0, 0.05])
    qd = np.array([0.3, -0.2, 0.5, 0.1, -0.4, 0.7])
    _, v, jac = m.point_state(fid, Q0, qd)
    f = np.array([3.0, -1.0, 25.0])
    assert float(f @ v) == pytest.approx(float((jac.T @ f) @ qd), rel=1e-12)


def test_add_point_frame_rejects_unknown_frame():
    m = PinocchioModel.from_urdf_file(URDF)
    with pytest.raises(ValueError, match='not in the model'):
        m.add_point_frame('x', 'no_such_link')


# --------------------------------------------------------------------------- armature, perturbation
def test_armature_adds_to_mass_matrix_diagonal_and_forward_dynamics():
    bare = PinocchioModel.from_urdf_file(URDF)
    arm = PinocchioModel.from_urdf_file(URDF, armature=ARMATURE)
    assert np.allclose(arm.mass_matrix(Q0) - bare.mass_matrix(Q0), np.diag(ARMATURE), atol=1e-12)
    qd = np.array([0.1, -0.2, 0.3, 0.0, 0.2, -0.1])
    tau = np.array([5.0, 40.0, -10.0, 1.0, 0.5, 0.2])
    qdd = arm.forward_dynamics(Q0, qd, tau)
    assert np.allclose(arm.mass_matrix(Q0) @ qdd + arm.nonlinear_effects(Q0, qd), tau, atol=1e-9)
    with pytest.raises(ValueError, match='armature'):
        PinocchioModel.from_urdf_file(URDF, armature=[0.1, 0.2])


def test_perturbed_inertias_scale_mass_inertia_and_shift_com():
    base = PinocchioModel.from_urdf_file(URDF).model
    com = np.tile([0.005, -0.005, 0.002], 6)
    pert = perturbed_inertias(base, [1.1] * 6, 0.5, com)
    for i in range(1, base.njoints):
        a, b = base.inertias[i], pert.inertias[i]
        assert b.mass == pytest.approx(1.1 * a.mass)
        assert np.allclose(b.lever, a.lever + [0.005, -0.005, 0.002])
        assert np.allclose(b.inertia, 0.5 * a.inertia)
    # The original is untouched, and gravity torque changes (the uncertainty the paper is about).
    assert base.inertias[2].mass == pytest.approx(8.393)
    g0 = PinocchioModel(base).gravity(Q0)
    g1 = PinocchioModel(pert).gravity(Q0)
    assert np.max(np.abs(g1 - g0)) > 1.0
    with pytest.raises(ValueError):
        perturbed_inertias(base, [1.0, -1.0, 1, 1, 1, 1])


def _params(declared, **over):
    p = {x.name: x.default for x in declared}
    p.update(over)
    return p


def test_make_model_urdf_from_parameters():
    p = _params(PLANT_PARAMS, **{'model.type': 'urdf', 'model.urdf_path': 'urdf/ur5_class_arm.urdf',
                                 'model.armature': ARMATURE, 'model.mass_scale': [1.05],
                                 'model.com_offset': [0.0]})
    m = make_model(p)
    assert m.dof == 6
    assert m.model.inertias[2].mass == pytest.approx(1.05 * 8.393)
    assert np.allclose(m.model.armature, ARMATURE)
    with pytest.raises(ParameterError, match='model.com_offset'):
        make_model({**p, 'model.com_offset': [0.0, 0.1]})
    with pytest.raises(ParameterError, match='model.armature'):
        make_model({**p, 'model.armature': [0.1, 0.2]})
    with pytest.raises(ParameterError, match='model.urdf_path'):
        make_model({**p, 'model.urdf_path': '/no/such.urdf'})


# --------------------------------------------------------------------------- telemetry layout, interval
def test_nric_telemetry_rows_round_trip():
    n = 6
    cols = iface.nric_columns(n)
    assert len(cols) == len(iface.NRIC_SCALARS) + n * len(iface.NRIC_VECTORS)
    data = np.arange(3 * len(cols), dtype=float).reshape(3, len(cols))
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='tick', size=3, stride=3 * len(cols)),
                      MultiArrayDimension(label=','.join(cols), size=len(cols), stride=len(cols))]
    msg.data = data.ravel().tolist()
    rows, idx = iface.nric_rows(msg)
    assert np.array_equal(rows, data)
    assert rows[:, idx['e_nr']].shape == (3, n)
    assert np.array_equal(rows[:, idx['status']].ravel(), data[:, cols.index('status')])
    assert np.array_equal(rows[1, idx['gtmu']], data[1, cols.index('gtmu[0]'):cols.index('gtmu[5]') + 1])
    msg.layout.dim[1].size = len(cols) - 1
    with pytest.raises(ValueError):
        iface.nric_rows(msg)


def test_nominal_interval_is_clipped_to_catch_up_range():
    p = _params(CNRIC_PARAMS)
    T = p['control_period']
    assert cnric_interval(p, None, 123) == T
    assert cnric_interval(p, 0, int(0.2 * T * 1e9)) == T                     # never shorter than a period
    assert cnric_interval(p, 0, int(2 * T * 1e9)) == pytest.approx(2 * T)    # one missed sample: catch up
    assert cnric_interval(p, 0, int(100 * T * 1e9)) == pytest.approx(p['max_catch_up_periods'] * T)


def test_contact_pushes_the_robot_out_of_the_obstacle():
    """The sign of J^T f: the acceleration the contact force causes moves the touching point out along the
    normal (n . J M^-1 J^T f > 0), at any configuration."""
    m = PinocchioModel.from_urdf_file(URDF, armature=ARMATURE)
    fid = m.add_point_frame('finger', 'tool0', [0.0, 0.0, 0.05])
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = Q0 + 0.3 * rng.standard_normal(6)
        p, _, jac = m.point_state(fid, q, np.zeros(6))
        normal = rng.standard_normal(3)
        normal /= np.linalg.norm(normal)
        wall = PlaneContact(p + 0.01 * normal, normal, stiffness=2000.0)   # the point is 1 cm inside
        f = wall.force(p, np.zeros(3))
        assert f @ normal == pytest.approx(20.0)
        qdd = m.forward_dynamics(q, np.zeros(6), m.gravity(q) + jac.T @ f)  # gravity held, contact added
        assert float(normal @ (jac @ qdd)) > 0.0


def test_nominal_timing_catches_up_a_missed_sample_and_keeps_a_slow_rate():
    p = _params(CNRIC_PARAMS)
    T = p['control_period']
    ns = lambda t: int(round(t * 1e9))
    assert cnric_timing(p, None, 5, None) == (0.0, T)                     # restart
    assert cnric_timing(p, 0, ns(T), T) == pytest.approx((0.0, T))        # steady 2 kHz: no catch-up
    c, h = cnric_timing(p, 0, ns(2 * T), T)                               # one missed sample
    assert c == pytest.approx(T) and h == pytest.approx(2 * T)
    c, h = cnric_timing(p, 0, ns(T), 2 * T)                               # back to 2 kHz: move back T
    assert c == pytest.approx(-T) and h == pytest.approx(T)
    assert cnric_timing(p, 0, ns(4 * T), 4 * T) == pytest.approx((0.0, 4 * T))   # a slow stream: its own rate
