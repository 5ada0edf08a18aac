"""Tests of the robot model input: DH/YAML description, URDF export and validation."""

import copy
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation
import yaml

from ffsm_analysis.model.description import (
    ModelError,
    build_model,
    build_model_from_urdf,
    description_to_urdf,
    parse_description,
)

PKG = Path(__file__).resolve().parents[1]
YAML_PATH = PKG / 'models' / 'paper_7dof.yaml'
URDF_PATH = PKG / 'models' / 'paper_7dof.urdf'

# Section 5.1 of the paper: configurations A and B, both at the initial EE pose x_e_ini.
Q_A_DEG = [-43.64, -30.52, -8.78, -80.62, 95.05, -155.86, 53.02]
Q_B_DEG = [-16.04, 5.63, -84.71, 66.31, -159.87, 13.56, -102.28]
X_E_INI = np.array([-4.55, -6.7, 7.85, 1.5, 0.0, -3.0])

# Table 1 of the paper, written out independently of the YAML file.
D1 = D7 = 1.2
D2 = D3 = D5 = D6 = 0.53
D4 = 0.52
A3 = A4 = 5.8
TABLE_D = [D1, D2, 0.0, D3 + D4 + D5, 0.0, D6, D7]
TABLE_A = [0.0, 0.0, A3, A4, 0.0, 0.0, 0.0]
TABLE_ALPHA = np.deg2rad([90.0, -90.0, 0.0, 0.0, 90.0, -90.0, 0.0])
TABLE_OFFSET = np.deg2rad([0.0, 90.0, 0.0, 0.0, 0.0, -90.0, 0.0])
MOUNT = np.array([-0.2, 0.0, 2.0])


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    t = np.eye(4)
    t[1:3, 1:3] = [[c, -s], [s, c]]
    return t


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    return t


def trans(x, y, z):
    t = np.eye(4)
    t[:3, 3] = [x, y, z]
    return t


def standard_dh_fk(q_m):
    """Base-frame EE pose, standard DH: T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)."""
    t = trans(*MOUNT)
    for th, d, a, al, off in zip(q_m, TABLE_D, TABLE_A, TABLE_ALPHA, TABLE_OFFSET,
                                 strict=True):
        t = t @ rot_z(th + off) @ trans(0.0, 0.0, d) @ trans(a, 0.0, 0.0) @ rot_x(al)
    return t


def modified_dh_fk(q_m):
    """Modified DH reading: T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)."""
    t = trans(*MOUNT)
    for th, d, a, al, off in zip(q_m, TABLE_D, TABLE_A, TABLE_ALPHA, TABLE_OFFSET,
                                 strict=True):
        t = t @ rot_x(al) @ trans(a, 0.0, 0.0) @ rot_z(th + off) @ trans(0.0, 0.0, d)
    return t


def paper_pose(x):
    """Homogeneous transform of a paper pose vector, R = Rz(phi1) Ry(phi2) Rx(phi3)."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler('ZYX', x[3:]).as_matrix()
    t[:3, 3] = x[:3]
    return t


def rotation_angle(r1, r2):
    return float(np.linalg.norm(pin.log3(r1.T @ r2)))


def random_q(rng, n=7):
    xyz = rng.uniform(-3.0, 3.0, 3)
    quat = Rotation.random(random_state=rng).as_quat()  # x, y, z, w
    return np.r_[xyz, quat, rng.uniform(-math.pi, math.pi, n)]


def rel_err(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / max(np.linalg.norm(b), 1e-300)


@pytest.fixture()
def raw_spec():
    with open(YAML_PATH, encoding='utf-8') as f:
        return yaml.safe_load(f)


# --- kinematic convention against the paper -----------------------------------------------------
@pytest.mark.parametrize('q_deg', [Q_A_DEG, Q_B_DEG], ids=['A', 'B'])
def test_configurations_a_and_b_reach_x_e_ini(system, q_deg):
    pose = system.ee_pose_fixed_base(np.deg2rad(q_deg))
    target = paper_pose(X_E_INI)
    assert np.linalg.norm(pose.translation - target[:3, 3]) < 2e-3
    assert rotation_angle(pose.rotation, target[:3, :3]) < 2e-3


@pytest.mark.parametrize('q_deg', [Q_A_DEG, Q_B_DEG], ids=['A', 'B'])
def test_independent_standard_dh_reaches_x_e_ini(q_deg):
    t = standard_dh_fk(np.deg2rad(q_deg))
    target = paper_pose(X_E_INI)
    assert np.linalg.norm(t[:3, 3] - target[:3, 3]) < 2e-3
    assert rotation_angle(t[:3, :3], target[:3, :3]) < 2e-3


@pytest.mark.parametrize('q_deg', [Q_A_DEG, Q_B_DEG], ids=['A', 'B'])
def test_modified_dh_reading_misses_x_e_ini(q_deg):
    # Documents the convention choice: Table 1's a_{i-1}/alpha_{i-1} header does not fit A, B.
    t = modified_dh_fk(np.deg2rad(q_deg))
    assert np.linalg.norm(t[:3, 3] - X_E_INI[:3]) > 1.0


def test_ee_pose_equals_independent_standard_dh(system):
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = random_q(rng)
        base = pin.XYZQUATToSE3(q[:7])
        expected = base.homogeneous @ standard_dh_fk(q[7:])
        pose = system.ee_pose(q)
        np.testing.assert_allclose(pose.homogeneous, expected, atol=1e-10)


def test_model_structure(desc):
    model = build_model(desc)
    assert model.nq == 14 and model.nv == 13
    assert model.names[1] == 'base'
    assert list(model.names)[2:] == [f'joint{i}' for i in range(1, 8)]
    assert model.existFrame('ee')
    assert np.allclose(model.gravity.vector, 0.0)
    total = sum(model.inertias[i].mass for i in range(1, model.njoints))
    assert total == pytest.approx(7.5e4 + 30 + 30 + 70 + 75 + 30 + 30 + 40)
    # link 3's (5.8 m boom) CoM at its mid-point, 2.9 m along the common normal
    assert np.allclose(model.inertias[4].lever, [2.9, 0.0, 0.0])
    # link 4's Izx = -4 is an off-diagonal entry of the tensor
    assert model.inertias[5].inertia[0, 2] == pytest.approx(-4.0)


# --- YAML model vs generated URDF model ---------------------------------------------------------
def _compare_models(m1, m2, rng):
    d1, d2 = m1.createData(), m2.createData()
    ee1, ee2 = m1.getFrameId('ee'), m2.getFrameId('ee')
    for _ in range(5):
        q = random_q(rng)
        v = rng.normal(size=13) * 0.1
        a = rng.normal(size=13) * 0.1
        assert rel_err(pin.crba(m2, d2, q), pin.crba(m1, d1, q)) < 1e-9
        j1 = pin.computeFrameJacobian(m1, d1, q, ee1, pin.LOCAL_WORLD_ALIGNED)
        j2 = pin.computeFrameJacobian(m2, d2, q, ee2, pin.LOCAL_WORLD_ALIGNED)
        assert rel_err(j2, j1) < 1e-9
        pin.framesForwardKinematics(m1, d1, q)
        pin.framesForwardKinematics(m2, d2, q)
        assert rel_err(d2.oMf[ee2].homogeneous, d1.oMf[ee1].homogeneous) < 1e-9
        assert rel_err(pin.rnea(m2, d2, q, v, a), pin.rnea(m1, d1, q, v, a)) < 1e-9


def test_urdf_text_model_matches_yaml_model(desc):
    _compare_models(build_model(desc), build_model_from_urdf(description_to_urdf(desc)),
                    np.random.default_rng(2))


def test_urdf_file_model_matches_yaml_model(desc, tmp_path):
    path = tmp_path / 'robot.urdf'
    path.write_text(description_to_urdf(desc), encoding='utf-8')
    model = build_model_from_urdf(path)
    assert model.names[1] == 'base'
    _compare_models(build_model(desc), model, np.random.default_rng(3))


def test_urdf_missing_file_raises(tmp_path):
    with pytest.raises(ModelError, match='robot_description'):
        build_model_from_urdf(tmp_path / 'missing.urdf')


def test_shipped_urdf_is_up_to_date(desc):
    if not URDF_PATH.is_file():
        pytest.skip(f'{URDF_PATH.name} is not shipped (generate it with python -m '
                    'ffsm_analysis.model.description models/paper_7dof.yaml '
                    'models/paper_7dof.urdf)')
    assert URDF_PATH.read_text(encoding='utf-8') == description_to_urdf(desc)


# --- validation ---------------------------------------------------------------------------------
def _mutate(spec, fn):
    spec = copy.deepcopy(spec)
    fn(spec)
    return spec


def _set_link(i, key, value):
    def fn(spec):
        spec['joints'][i]['link'][key] = value
    return fn


def _set_inertia(i, **entries):
    def fn(spec):
        spec['joints'][i]['link']['inertia'].update(entries)
    return fn


def _set_dh(i, key, value):
    def fn(spec):
        spec['joints'][i]['dh'][key] = value
    return fn


def _set_limits(i, **entries):
    def fn(spec):
        spec['joints'][i]['limits'].update(entries)
    return fn


def _joints_not_list(spec):
    spec['joints'] = {'joint1': spec['joints'][0]}


def _duplicate_names(spec):
    spec['joints'][3]['name'] = spec['joints'][1]['name']


BAD_MODELS = [
    ('negative_mass', _set_link(2, 'mass', -70.0), 'joints[2].link.mass'),
    ('zero_mass', _set_link(0, 'mass', 0.0), 'joints[0].link.mass'),
    ('not_positive_definite', _set_inertia(1, ixx=-0.57), 'joints[1].link.inertia'),
    ('triangle_inequality', _set_inertia(2, ixx=1.0, iyy=1.0, izz=3.0),
     'joints[2].link.inertia'),
    ('com_length', _set_link(4, 'com', [0.0, 0.265]), 'joints[4].link.com'),
    ('nan_dh', _set_dh(3, 'd', float('nan')), 'joints[3].dh.d'),
    ('nan_alpha', _set_dh(5, 'alpha_deg', float('nan')), 'joints[5].dh.alpha_deg'),
    ('joints_not_list', _joints_not_list, 'joints'),
    ('lower_equals_upper', _set_limits(6, lower_deg=10.0, upper_deg=10.0), 'joints[6].limits'),
    ('lower_above_upper', _set_limits(0, lower_deg=50.0, upper_deg=-50.0), 'joints[0].limits'),
    ('duplicate_names', _duplicate_names, 'joints'),
]


def test_shipped_yaml_parses(raw_spec):
    desc = parse_description(raw_spec)
    assert desc.n == 7


@pytest.mark.parametrize('mutation,field', [(m, f) for _, m, f in BAD_MODELS],
                         ids=[name for name, _, _ in BAD_MODELS])
def test_bad_model_raises_naming_field(raw_spec, mutation, field):
    with pytest.raises(ModelError) as info:
        parse_description(_mutate(raw_spec, mutation))
    assert str(info.value).startswith(field + ':') or str(info.value).startswith(field + ' '), \
        str(info.value)


def test_bad_base_inertia_names_base(raw_spec):
    spec = _mutate(raw_spec, lambda s: s['base']['inertia'].update(ixy=1e6))
    with pytest.raises(ModelError, match=r'^base\.inertia'):
        parse_description(spec)


def test_load_model_by_suffix(tmp_path):
    from ffsm_analysis.model.description import load_description, load_model

    yaml_model = load_model(YAML_PATH)
    urdf_path = tmp_path / 'arm.urdf'
    urdf_path.write_text(description_to_urdf(load_description(YAML_PATH)), encoding='utf-8')
    urdf_model = load_model(urdf_path)
    assert yaml_model.nv == urdf_model.nv == 13
    mass = sum(i.mass for i in yaml_model.inertias)
    assert mass == pytest.approx(sum(i.mass for i in urdf_model.inertias))
    with pytest.raises(ModelError, match='model file'):
        load_model(tmp_path / 'arm.sdf')
