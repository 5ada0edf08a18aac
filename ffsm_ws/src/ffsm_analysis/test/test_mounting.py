"""Mounting an arm URDF on a spacecraft (``mounting.py``), checked against independent evidence.

* masses and the composite inertia about the system CoM: a numpy parallel-axis sum over the
  *original* arm URDF's links, placed by a hand-written forward kinematics (URDF joint origins and
  Rodrigues rotations), against Pinocchio's centroidal map of the mounted model;
* end-effector pose: the arm's own forward kinematics (Pinocchio fixed-base model of the
  unmodified URDF, and the hand chain) composed with the mount transform;
* a heavy spacecraft: the generalized Jacobian J* (Eq. 3) tends to the fixed-base Jacobian as
  1/mass and the zero-momentum base rate to 0;
* the Canadarm2 root replacement: its 244 kg ``Base_SSRMS`` stays in the arm.
"""

from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from ffsm_analysis.model.description import ModelError, load_urdf
from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.model.mounting import (
    SpacecraftSpec,
    light_base_warning,
    mount_urdf,
    read_robot_file,
)
from ffsm_analysis.scenario.config import build_system

MODELS = Path(__file__).resolve().parents[1] / 'models'
CANADARM2 = MODELS / 'SSRMS_Canadarm2.urdf'
CANADARM2_MASS = 2 * 243.66 + 4 * 105.98 + 314.88 + 279.2     # the URDF's <mass> values, kg
# A mount that exercises every term: offset CoM, full inertia tensor, rotated mount.
SPEC = SpacecraftSpec.validated(
    5.0e4, [[4.0e5, 2.0e3, -1.0e3], [2.0e3, 5.0e5, 3.0e3], [-1.0e3, 3.0e3, 6.0e5]],
    com=[0.4, 0.1, -0.3], mount_xyz=[1.5, -0.7, 4.0], mount_rpy=[0.3, -0.2, 1.1])


def arm_text() -> str:
    return CANADARM2.read_text()


# --- an independent reading of the URDF (no Pinocchio) ----------------------------------------
def _xyz_rpy(elem):
    if elem is None:
        return np.zeros(3), np.eye(3)
    xyz = np.array([float(v) for v in elem.get('xyz', '0 0 0').split()])
    rpy = [float(v) for v in elem.get('rpy', '0 0 0').split()]
    return xyz, Rotation.from_euler('xyz', rpy).as_matrix()     # URDF: fixed axes x, y, z


def _rodrigues(axis, angle):
    return Rotation.from_rotvec(np.asarray(axis) / np.linalg.norm(axis) * angle).as_matrix()


def hand_links(text: str, q: dict[str, float]):
    """Per link at joint values q: world rotation, origin, mass, CoM and inertia (world axes)."""
    root = ET.fromstring(text)
    joints = root.findall('joint')
    child_of = {j.find('child').get('link'): j for j in joints}
    links = {lk.get('name'): lk for lk in root.findall('link')}
    pose = {}

    def world(name):
        if name not in pose:
            j = child_of.get(name)
            if j is None:
                pose[name] = (np.eye(3), np.zeros(3))
            else:
                rp, pp = world(j.find('parent').get('link'))
                xyz, rot = _xyz_rpy(j.find('origin'))
                r = rp @ rot
                if j.get('type') != 'fixed':
                    axis = [float(v) for v in j.find('axis').get('xyz').split()]
                    r = r @ _rodrigues(axis, q.get(j.get('name'), 0.0))
                pose[name] = (r, pp + rp @ xyz)
        return pose[name]

    out = {}
    for name, lk in links.items():
        r, p = world(name)
        inertial = lk.find('inertial')
        if inertial is None:
            out[name] = (r, p, 0.0, p, np.zeros((3, 3)))
            continue
        xyz, ro = _xyz_rpy(inertial.find('origin'))
        i = inertial.find('inertia')
        g = {k: float(i.get(k, 0.0)) for k in ('ixx', 'iyy', 'izz', 'ixy', 'ixz', 'iyz')}
        mat = np.array([[g['ixx'], g['ixy'], g['ixz']], [g['ixy'], g['iyy'], g['iyz']],
                        [g['ixz'], g['iyz'], g['izz']]])
        rw = r @ ro
        out[name] = (r, p, float(inertial.find('mass').get('value')), p + r @ xyz,
                     rw @ mat @ rw.T)
    return out


def parallel_axis(bodies):
    """Total mass, CoM and inertia about the CoM of (mass, CoM, inertia about own CoM) bodies."""
    m = sum(b[0] for b in bodies)
    c = sum(b[0] * b[1] for b in bodies) / m
    inertia = np.zeros((3, 3))
    for mi, ci, ii in bodies:
        d = ci - c
        inertia += ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, inertia


def _mounted_system(spec=SPEC, ee='EE_SSRMS'):
    mounted = mount_urdf(arm_text(), spec)
    um = load_urdf(mounted.urdf, ee)
    return mounted, FreeFloatingManipulator(um.model, unbounded=um.unbounded)


# --- tests ----------------------------------------------------------------------------------
def test_shipped_canadarm2_is_the_unmodified_file():
    """The shipped copy is byte for byte the published file (md5 of /work/shared/robots)."""
    import hashlib

    assert hashlib.md5(CANADARM2.read_bytes()).hexdigest() == '2006bbb44beca0fbb61144e8b0f6b2f1'
    readme = (MODELS / 'README.md').read_text()
    assert 'SSRMS_Canadarm2.urdf' in readme and 'Apache-2.0' in readme
    assert '2006bbb44beca0fbb61144e8b0f6b2f1' in readme


@pytest.mark.parametrize('seed', [None, 3])
def test_mass_and_composite_inertia_equal_the_parallel_axis_sum(seed):
    """Pinocchio's centroidal inertia of the mounted model = the numpy parallel-axis sum.

    The sum runs over the original URDF's links (hand FK, mounted by the mount transform) and the
    spacecraft; tolerance 1e-9 relative: both are sums of the same few products in float64.
    """
    mounted, sysm = _mounted_system()
    rng = np.random.default_rng(seed)
    q = np.zeros(sysm.n) if seed is None else rng.uniform(-2.0, 2.0, sysm.n)
    links = hand_links(arm_text(), dict(zip(sysm.joint_names, q, strict=True)))
    mount = SPEC.mount()
    bodies = [(SPEC.mass, np.asarray(SPEC.com), SPEC.inertia_matrix)]
    for _, _, m, c, i in links.values():
        if m > 0.0:
            bodies.append((m, mount.rotation @ c + mount.translation,
                           mount.rotation @ i @ mount.rotation.T))
    m, c, inertia = parallel_axis(bodies)
    assert m == pytest.approx(SPEC.mass + CANADARM2_MASS, rel=1e-12)
    assert mounted.arm_mass == pytest.approx(CANADARM2_MASS, rel=1e-12)
    qf = sysm.configuration(q)
    assert sysm.center_of_mass(qf) == pytest.approx(c, rel=1e-9, abs=1e-9)
    # angular momentum of a rigid rotation about the base (joints still): I_c w, so the
    # angular-angular block of the centroidal map is I_c (base at identity: local = world axes)
    ag = pin.computeCentroidalMap(sysm.model, sysm.data, qf)
    np.testing.assert_allclose(ag[3:, 3:6], inertia, rtol=1e-9, atol=1e-9 * inertia.max())
    assert float(pin.computeTotalMass(sysm.model)) == pytest.approx(m, rel=1e-12)


def test_canadarm2_root_replacement_keeps_base_ssrms_in_the_arm():
    """Massless ``world`` + fixed ``world_joint`` are replaced; Base_SSRMS (243.66 kg) stays an
    arm body placed at mount * origin(world_joint) = 2 m above the mount frame."""
    mounted, sysm = _mounted_system()
    root = ET.fromstring(mounted.urdf)
    links = {lk.get('name'): lk for lk in root.findall('link')}
    assert mounted.replaced == 'world' and 'world' not in links
    assert 'world_joint' not in {j.get('name') for j in root.findall('joint')}
    assert float(links['spacecraft'].find('inertial/mass').get('value')) == SPEC.mass
    assert float(links['Base_SSRMS'].find('inertial/mass').get('value')) == 243.66
    assert mounted.mount_structure_mass == 243.66 and mounted.arm_mass == pytest.approx(
        CANADARM2_MASS)
    # the free-flyer body = spacecraft + what is fixed to it (Pinocchio merges fixed joints)
    assert sysm.model.inertias[1].mass == pytest.approx(SPEC.mass + 243.66, rel=1e-12)
    fid = sysm.model.getFrameId('Base_SSRMS')
    expected = SPEC.mount() * pin.SE3(np.eye(3), np.array([0.0, 0.0, 2.0]))
    assert sysm.model.frames[fid].placement.isApprox(expected, 1e-12)


def test_massive_root_link_is_kept_and_fixed_to_the_spacecraft():
    """A root link with mass (a flange) is not replaced: it hangs under the spacecraft."""
    text = arm_text().replace('<link name="world" />', '<link name="world"><inertial>'
                              '<mass value="1.7"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
                              'ixy="0" ixz="0" iyz="0"/></inertial></link>')
    mounted = mount_urdf(text, SPEC)
    assert mounted.replaced == '' and mounted.arm_mass == pytest.approx(CANADARM2_MASS + 1.7)
    root = ET.fromstring(mounted.urdf)
    mount = [j for j in root.findall('joint') if j.get('name') == 'spacecraft_mount'][0]
    assert mount.find('child').get('link') == 'world'
    um = load_urdf(mounted.urdf, 'EE_SSRMS')
    fid = um.model.getFrameId('world')
    assert um.model.frames[fid].placement.isApprox(SPEC.mount(), 1e-12)


@pytest.mark.parametrize('seed', [None, 1, 2])
def test_ee_pose_is_the_arm_fk_composed_with_the_mount(seed):
    """x_e = x_b * mount * FK_arm(q): FK_arm from the unmodified URDF as a fixed-base Pinocchio
    model and from the hand chain (both independent of mounting); 1e-12 (a few products)."""
    _, sysm = _mounted_system()
    rng = np.random.default_rng(seed)
    q = np.zeros(sysm.n) if seed is None else rng.uniform(-4.0, 4.0, sysm.n)
    base = pin.SE3.Identity() if seed is None else pin.SE3.Random()
    arm = pin.buildModelFromXML(arm_text())              # fixed base at the URDF root 'world'
    data = arm.createData()
    pin.framesForwardKinematics(arm, data, q)
    fk = data.oMf[arm.getFrameId('EE_SSRMS')]
    r, p = hand_links(arm_text(), dict(zip(sysm.joint_names, q, strict=True)))['EE_SSRMS'][:2]
    assert fk.isApprox(pin.SE3(r, p), 1e-12)
    got = sysm.ee_pose(sysm.configuration(q, base))
    assert got.isApprox(base * SPEC.mount() * fk, 1e-11)


def test_heavy_spacecraft_tends_to_the_fixed_base():
    """J* (Eq. 3) -> the fixed-base Jacobian and the zero-momentum base rate -> 0 as the
    spacecraft's mass and inertia grow: the correction J_b H_b^-1 H_bm is O(1/k)."""
    q = np.array([0.3, -0.8, 0.5, 1.9, -0.7, 0.4, 0.2])
    arm = pin.buildModelFromXML(arm_text())
    data = arm.createData()
    j_arm = pin.computeFrameJacobian(arm, data, q, arm.getFrameId('EE_SSRMS'),
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    errors, rates = [], []
    for k in (1.0, 1e2, 1e4, 1e6):
        spec = SpacecraftSpec.validated(CANADARM2_MASS * k, [2e4 * k, 2.5e4 * k, 3e4 * k],
                                        mount_xyz=SPEC.mount_xyz, mount_rpy=SPEC.mount_rpy)
        _, sysm = _mounted_system(spec)
        g = sysm.generalized_jacobian(sysm.configuration(q))
        rot = spec.mount().rotation
        x = np.block([[rot, np.zeros((3, 3))], [np.zeros((3, 3)), rot]])
        j_fixed = x @ j_arm
        errors.append(np.linalg.norm(g.j_star - j_fixed) / np.linalg.norm(j_fixed))
        rates.append(np.linalg.norm(g.j_bm))
    assert errors[0] > 0.1                        # a base as heavy as the arm: far from fixed
    for a, b in zip(errors[1:], errors[2:], strict=False):
        # O(1/(k + c)) once k >> c (c: the arm's inertia about the base in units of k = 1):
        # each factor 100 in k divides the error by a little under 100
        assert 50.0 < a / b < 101.0, errors
    assert errors[-1] < 1e-5 and rates[-1] < 1e-5 * rates[0]


BAD = [
    ({'mass': float('nan')}, 'model.spacecraft.mass'),
    ({'mass': -5.0}, 'model.spacecraft.mass'),
    ({'inertia': [1.0, 1.0, 3.0]}, 'triangle inequality'),
    ({'inertia': [1.0, -1.0, 1.0]}, 'positive definite'),
    ({'inertia': [1.0, 2.0, 3.0, 4.0]}, 'expected 3 or 9 values'),
    ({'inertia': [1, 2, 0, 0, 1, 0, 0, 0, 1]}, 'symmetric'),
    ({'com': [0.0, 1.0]}, 'model.spacecraft.com'),
    ({'mount_rpy': [0.0, float('inf'), 0.0]}, 'model.spacecraft.mount_rpy'),
    ({'mount_xyz': 'up'}, 'model.spacecraft.mount_xyz'),
    ({'color': 'white'}, 'unknown keys'),
    ({'mount_rpy_deg': [0.0, 0.0], 'mount_rpy': None}, 'mount_rpy'),
]


@pytest.mark.parametrize('change,message', BAD, ids=[m for _, m in BAD])
def test_spacecraft_values_are_validated_with_the_key_named(change, message):
    spec = {'mass': 100.0, 'inertia': [10.0, 12.0, 14.0]}
    spec.update(change)
    spec = {k: v for k, v in spec.items() if v is not None}
    with pytest.raises(ModelError, match=message.replace('(', r'\(')):
        SpacecraftSpec.parse(spec)


def test_spacecraft_parameters_are_validated_with_the_parameter_named():
    z = [0.0, 0.0, 0.0]
    assert SpacecraftSpec.from_parameters(0.0, z, z, z, z) is None
    with pytest.raises(ModelError, match='mount_xyz: set spacecraft_mass'):
        SpacecraftSpec.from_parameters(0.0, z, z, [1.0, 0.0, 0.0], z)
    with pytest.raises(ModelError, match='spacecraft_inertia: required'):
        SpacecraftSpec.from_parameters(10.0, z, z, z, z)
    with pytest.raises(ModelError, match='spacecraft_inertia: .*triangle'):
        SpacecraftSpec.from_parameters(10.0, z, [1.0, 1.0, 5.0], z, z)
    with pytest.raises(ModelError, match='spacecraft_mass: must be > 0'):
        SpacecraftSpec.from_parameters(-1.0, z, [1.0, 1.0, 1.0], z, z)
    nine = [2.0, 0.1, 0.0, 0.1, 3.0, 0.0, 0.0, 0.0, 4.0]
    spec = SpacecraftSpec.from_parameters(7, z, nine, [1, 2, 3], z)     # integers are fine
    assert spec.mass == 7.0 and spec.inertia_matrix[0, 1] == 0.1 and spec.mount_xyz == (1, 2, 3)
    assert SpacecraftSpec.parse({'mass': 1.0, 'inertia': [1, 1, 1], 'mount_rpy_deg': [0, 90, 0]}
                                ).mount_rpy == pytest.approx((0.0, np.pi / 2, 0.0))


def test_light_spacecraft_and_light_root_are_warned():
    """A base lighter than the arm: warned when mounted and when an arm URDF floats as is."""
    light = SpacecraftSpec.validated(200.0, [50.0, 50.0, 50.0])
    assert 'lighter than the arm' in mount_urdf(arm_text(), light).warnings[0]
    assert mount_urdf(arm_text(), SPEC).warnings == []
    um = load_urdf(arm_text(), 'EE_SSRMS')
    warning = light_base_warning(um.model, 'robot_description', 'world')
    assert "'world'" in warning and '243.66 kg' in warning
    built = build_system({}, robot_description=arm_text(), end_effector_frame='EE_SSRMS')
    assert built.warnings == [warning]
    for robot in ('smallsat_6dof.urdf', 'chaser_6dof_thirdparty.urdf'):
        um = load_urdf(MODELS / robot, 'EE_Link' if 'chaser' in robot else 'gripper_tcp')
        assert light_base_warning(um.model, robot) is None


XACRO = """<?xml version="1.0"?>
<robot name="two_link" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="L" value="0.8"/>
  <xacro:macro name="link" params="name mass">
    <link name="${name}">
      <inertial><origin xyz="${L/2} 0 0"/><mass value="${mass}"/>
        <inertia ixx="0.01" iyy="${mass*L*L/12}" izz="${mass*L*L/12}" ixy="0" ixz="0" iyz="0"/>
      </inertial>
    </link>
  </xacro:macro>
  <link name="flange"/>
  <xacro:link name="upper" mass="4.0"/>
  <xacro:link name="lower" mass="3.0"/>
  <link name="tool"><inertial><mass value="0.5"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="fix" type="fixed"><parent link="flange"/><child link="upper"/>
    <origin xyz="0 0 0.1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/>
    <origin xyz="${L} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="0.5" effort="30"/></joint>
  <joint name="wrist" type="continuous"><parent link="lower"/><child link="tool"/>
    <origin xyz="${L} 0 0"/><axis xyz="0 0 1"/><limit velocity="0.5" effort="10"/></joint>
</robot>
"""


def test_xacro_arm_is_expanded_and_mounted(tmp_path):
    """xacro properties and macros expand (the `xacro` package); the massless flange with its
    fixed joint is replaced; the mounted model is the hand-computed one."""
    path = tmp_path / 'two_link.urdf.xacro'
    path.write_text(XACRO)
    text = read_robot_file(path)
    assert '${' not in text and 'xacro:' not in text.replace('xmlns:xacro', '')
    spec = SpacecraftSpec.validated(50.0, [5.0, 6.0, 7.0], mount_xyz=[0.2, 0.0, 0.3])
    mounted = mount_urdf(text, spec, 'two_link')
    assert mounted.replaced == 'flange' and mounted.arm_mass == 7.5
    um = load_urdf(mounted.urdf)
    sysm = FreeFloatingManipulator(um.model, unbounded=um.unbounded)
    assert sysm.joint_names == ['elbow', 'wrist'] and list(um.unbounded) == [False, True]
    # tool at q = 0: mount (0.2, 0, 0.3) + fixed origin (0, 0, 0.1) + 2 L along x
    ee = sysm.ee_pose(sysm.configuration(np.zeros(2)))
    np.testing.assert_allclose(ee.translation, [0.2 + 1.6, 0.0, 0.4], atol=1e-12)
    assert pin.computeTotalMass(um.model) == pytest.approx(57.5)
    with pytest.raises(ModelError, match='xacro could not expand'):
        bad = tmp_path / 'bad.xacro'
        bad.write_text(XACRO.replace('${L}', '${undefined_property}'))
        read_robot_file(bad)
