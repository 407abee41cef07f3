"""A user's own arm: the C-NRIC builds from a 7-joint URDF with no per-joint list given. Every per-joint
parameter defaults to one value for all joints, and the torque limit to the URDF's <limit effort>."""
import numpy as np

from dob_control_ros.systems.arm_cnric.schema import CNRIC_PARAMS, cnric_from_params
from dob_control_ros.systems.euler_lagrange.schema import make_model, reference_from_params

EFFORTS = [120.0, 110.0, 90.0, 60.0, 30.0, 20.0, 10.0]


def chain_urdf(efforts):
    links = ['<link name="base"/>']
    joints = []
    for i, e in enumerate(efforts):
        links.append(f'<link name="l{i}"><inertial><origin xyz="0 0 0.1"/><mass value="{2.0 - 0.2 * i}"/>'
                     '<inertia ixx="0.02" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')
        parent = 'base' if i == 0 else f'l{i - 1}'
        axis = '0 0 1' if i % 2 == 0 else '0 1 0'
        joints.append(f'<joint name="j{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
                      f'<origin xyz="0 0 0.2"/><axis xyz="{axis}"/>'
                      f'<limit lower="-3" upper="3" effort="{e}" velocity="3"/></joint>')
    return '<robot name="seven">' + ''.join(links + joints) + '</robot>'


def test_cnric_on_a_7_joint_urdf_with_the_schema_defaults(tmp_path):
    path = tmp_path / 'seven.urdf'
    path.write_text(chain_urdf(EFFORTS))
    p = {q.name: q.default for q in CNRIC_PARAMS}
    p.update({'model.type': 'urdf', 'model.urdf_path': str(path)})
    model = make_model(p)
    assert model.dof == 7
    ctl = cnric_from_params(p, model)
    assert ctl.torque_limit.tolist() == EFFORTS                           # from the URDF
    assert ctl.K.tolist() == [132.0] * 7                                  # one value for every joint
    ref = reference_from_params(p, 7)
    q = np.full(7, 0.1)
    ctl.reset(q, np.zeros(7))
    out = ctl.step(q, np.zeros(7), *ref(0.0))
    assert out.status == 'solved' and np.all(np.isfinite(out.tau)) and out.tau.shape == (7,)
    assert np.all(np.abs(out.tau) <= np.array(EFFORTS))


def test_an_explicit_torque_limit_wins_over_the_urdf(tmp_path):
    path = tmp_path / 'seven.urdf'
    path.write_text(chain_urdf(EFFORTS))
    p = {q.name: q.default for q in CNRIC_PARAMS}
    p.update({'model.type': 'urdf', 'model.urdf_path': str(path), 'torque_limit': [5.0]})
    ctl = cnric_from_params(p, make_model(p))
    assert ctl.torque_limit.tolist() == [5.0] * 7
