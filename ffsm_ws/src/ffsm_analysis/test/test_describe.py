"""Describing a robot, payload frames, goals relative to the start, and the TF link tree (core).

Independent evidence: the model files read back with yaml / ElementTree (joint types, limits,
masses), the paper's printed x_e_ini for configuration A, rotation matrices multiplied out by
hand, and a forward kinematics of the URDF written here from the URDF rules (joint origin, then
the motion about the joint axis), without Pinocchio.
"""

import math
from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import yaml

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.model.link_tree import LinkTree
from ffsm_analysis.model.payload import Payload, PayloadError
from ffsm_analysis.model.poses import displaced, pose_text
from ffsm_analysis.model.scene import robot_description_text
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.motion.trajectory import EeTrajectory, TaskError
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.scenario.describe import describe_robot

PKG = Path(__file__).resolve().parents[1]
MODELS = PKG / 'models'
CONFIG = PKG / 'config'


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_rotation(axis, angle):
    """Rodrigues' formula."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * kx @ kx


def urdf_link_poses(text, q_by_joint, base_rot, base_pos):
    """Pose (R, p) of every URDF link in the inertial frame, by the URDF rules only.

    child = parent * origin(xyz, rpy: R = Rz(y) Ry(p) Rx(r)) * motion(axis, q).
    """
    root = ET.fromstring(text)
    joints = list(root.iter('joint'))
    children = {j.find('child').get('link') for j in joints}
    top = [lk.get('name') for lk in root.iter('link') if lk.get('name') not in children]
    poses = {top[0]: (np.asarray(base_rot), np.asarray(base_pos, float))}
    pending = joints
    while pending:
        rest = []
        for j in pending:
            parent, child = j.find('parent').get('link'), j.find('child').get('link')
            if parent not in poses:
                rest.append(j)
                continue
            o = j.find('origin')
            xyz = np.array([float(v) for v in (o.get('xyz', '0 0 0') if o is not None
                                               else '0 0 0').split()])
            r, p, y = (float(v) for v in (o.get('rpy', '0 0 0') if o is not None
                                          else '0 0 0').split())
            rot_o = rz(y) @ ry(p) @ rx(r)
            a = j.find('axis')
            axis = [float(v) for v in (a.get('xyz') if a is not None else '1 0 0').split()]
            q = q_by_joint.get(j.get('name'), 0.0)
            kind = j.get('type')
            rot_m = axis_rotation(axis, q) if kind in ('revolute', 'continuous') else np.eye(3)
            pos_m = q * np.asarray(axis) if kind == 'prismatic' else np.zeros(3)
            rp, pp = poses[parent]
            rot_j = rp @ rot_o
            poses[child] = (rot_j @ rot_m, pp + rp @ xyz + rot_j @ pos_m)
        assert len(rest) < len(pending)
        pending = rest
    return poses


@pytest.fixture(scope='module')
def variant():
    return load_scenario('variant_base_inertia')


def chaser_text():
    return (MODELS / 'chaser_6dof_thirdparty.urdf').read_text()


@pytest.fixture(scope='module')
def chaser():
    return load_scenario('smallsat_6dof', chaser_text(), 'EE_Link')


# --- describe_robot ------------------------------------------------------------------------------
def test_describe_paper_scenario_against_its_files(variant):
    s = describe_robot(variant)
    paper = yaml.safe_load((CONFIG / 'paper.yaml').read_text())['limits']
    dh = yaml.safe_load((MODELS / 'paper_7dof.yaml').read_text())
    assert [j.name for j in s.joints] == [f'joint{i}' for i in range(1, 8)]
    for j in s.joints:
        assert j.type == 'revolute' and not j.unbounded
        assert j.limits['q_min'] == pytest.approx(math.radians(paper['q_min_deg']))
        assert j.limits['qdot_max'] == pytest.approx(math.radians(paper['qdot_max_deg_s']))
        assert (j.limits['tau_min'], j.limits['tau_max']) == (paper['tau_min'], paper['tau_max'])
        assert set(j.sources.values()) == {'scenario'}       # paper.yaml sets all five
    assert [j.child_link for j in s.joints] == [f'link{i}' for i in range(1, 8)]
    assert s.base_mass == float(dh['base']['mass'])       # YAML 1.1 reads 7.5e4 as text
    assert s.arm_mass == pytest.approx(sum(j['link']['mass'] for j in dh['joints']))   # 305 kg
    assert s.link_masses[1:] == [j['link']['mass'] for j in dh['joints']]
    assert (s.payload_mass, s.payload_frame, s.last_link_frame) == (3.0e4, 'link7', 'link7')
    assert s.end_effector_frame == 'ee_link' and {'ee', 'ee_link', 'link7'} <= set(s.frame_names)
    assert 'universe' not in s.frame_names and s.configuration == 'A' and s.warnings == []
    # Configuration A puts the end effector at the paper's printed x_e_ini (Sec. 5.2), within the
    # rounding of the printed angles (0.01 deg over ~15 m of arm: ~2e-3).
    assert np.allclose(s.ee_pose.translation, [-4.55, -6.7, 7.85], atol=2e-3)
    printed = rz(1.5) @ ry(0.0) @ rx(-3.0)
    assert np.linalg.norm(pin.log3(printed.T @ s.ee_pose.rotation)) < 2e-3
    # The Euler vector is the ZYX convention multiplied out by hand.
    x, y, z, a, b, c = s.ee_pose_vector
    assert np.allclose(rz(a) @ ry(b) @ rx(c), s.ee_pose.rotation, atol=1e-12)
    assert np.allclose([x, y, z], s.ee_pose.translation, atol=0.0)
    assert s.euler_convention.startswith('ZYX')


def test_describe_configuration_and_base_pose(variant):
    b = describe_robot(variant, configuration='B')
    assert b.configuration == 'B' and np.allclose(b.q, variant.configuration('B'))
    assert np.allclose(b.ee_pose.translation, [-4.55, -6.7, 7.85], atol=2e-3)   # B too
    q = np.zeros(7)
    a = describe_robot(variant, q=q)
    shift = pin.SE3(rz(0.3), np.array([1.0, 2.0, 3.0]))
    moved = describe_robot(variant, q=q, base_pose=shift)
    assert a.configuration == '' and np.allclose(a.q, q)
    # A rigid motion of the base moves the end effector with it.
    assert np.allclose(moved.ee_pose.translation,
                       rz(0.3) @ a.ee_pose.translation + [1.0, 2.0, 3.0], atol=1e-12)
    assert np.allclose(moved.ee_pose.rotation, rz(0.3) @ a.ee_pose.rotation, atol=1e-12)


@pytest.mark.parametrize('which', ['smallsat', 'chaser'])
def test_describe_urdf_robot_types_limits_sources_from_the_urdf(which, chaser):
    """The shipped URDF robot (real limits) and the third-party one (placeholders, 1e9)."""
    sc = chaser if which == 'chaser' else load_scenario('smallsat_6dof')
    text = chaser_text() if which == 'chaser' else (MODELS / 'smallsat_6dof.urdf').read_text()
    s = describe_robot(sc)
    root = ET.fromstring(text)
    urdf = {j.get('name'): j for j in root.iter('joint') if j.get('type') != 'fixed'}
    assert [j.name for j in s.joints] == list(urdf)
    for j in s.joints:
        xml = urdf[j.name]
        assert j.type == xml.get('type')
        assert j.child_link == xml.find('child').get('link')
        lim = xml.find('limit')
        # continuous, or revolute with placeholder limits (|limit| >= 1e6 rad): unbounded
        if xml.get('type') == 'continuous' or abs(float(lim.get('lower'))) >= 1e6:
            assert j.unbounded and j.limits['q_min'] == -math.inf and j.limits['q_max'] == math.inf
        else:
            assert j.limits['q_min'] == float(lim.get('lower'))
            assert j.limits['q_max'] == float(lim.get('upper'))
        rate, effort = float(lim.get('velocity')), float(lim.get('effort'))
        if which == 'chaser':
            assert rate == effort == 1e9 and j.limits['qdot_max'] == j.limits['tau_max'] \
                == -j.limits['tau_min'] == math.inf
        else:
            assert (j.limits['qdot_max'], j.limits['tau_min'], j.limits['tau_max']) == (
                rate, -effort, effort)
        assert set(j.sources.values()) == {'urdf'}           # smallsat_6dof sets none of them
    masses = {lk.get('name'): float(lk.find('inertial/mass').get('value'))
              for lk in root.iter('link') if lk.find('inertial') is not None}
    assert s.base_mass == masses['base_link']
    assert s.arm_mass == pytest.approx(sum(masses.values()) - masses['base_link'])
    assert s.last_link_frame == 'link6'
    if which == 'smallsat':
        assert s.end_effector_frame == 'gripper_tcp'
        assert [j.name for j in s.joints if j.type == 'continuous'] == [
            'shoulder_pan', 'wrist_1', 'wrist_3']
        assert not any('limits.' in w for w in s.warnings)
    else:
        assert s.end_effector_frame == 'EE_Link'
        assert any('limits.qdot_max' in w and 'Joint_1' in w for w in s.warnings)
        assert any('placeholder' in w for w in s.warnings)


def test_describe_refuses_bad_configurations(variant):
    with pytest.raises(ValueError, match=r'^q: expected 7 values'):
        describe_robot(variant, q=np.zeros(3))
    with pytest.raises(ValueError, match=r"^q: joint 'joint2' must be finite"):
        describe_robot(variant, q=[0.0, math.nan, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"^q: joint 'joint3' = 4 rad is outside its limits"):
        describe_robot(variant, q=[0.0, 0.0, 4.0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"^named_configuration: unknown 'Z'"):
        describe_robot(variant, configuration='Z')


def test_a_base_lighter_than_the_arm_is_warned():
    text = (MODELS / 'smallsat_6dof.urdf').read_text()
    root = ET.fromstring(text)
    base = next(lk for lk in root.iter('link') if lk.get('name') == 'base_link')
    base.find('inertial/mass').set('value', '1.0')
    base.find('inertial/inertia').attrib.update(ixx='0.01', iyy='0.01', izz='0.01')
    sc = load_scenario('smallsat_6dof', ET.tostring(root, encoding='unicode'))
    s = describe_robot(sc)
    assert s.base_mass == 1.0
    assert any('lighter than the arm (38 kg)' in w for w in s.warnings), s.warnings


# --- payload frames ------------------------------------------------------------------------------
def _fused(system, payload, lam=0.5):
    system.set_payload(payload, lam)
    body = system.model.inertias[system.last_joint].copy()
    system.set_payload(None)
    return body


def _same_body(a, b):
    assert a.mass == pytest.approx(b.mass, rel=1e-12)
    assert np.allclose(a.lever, b.lever, rtol=0.0, atol=1e-12)
    assert np.allclose(a.inertia, b.inertia, rtol=1e-12, atol=1e-6)  # entries ~1e6 kg m^2


def test_payload_in_the_end_effector_frame_equals_the_hand_transformed_one(variant):
    """Sigma_E = F_7 Tz(d_7) (joint 7: d = 1.2 m, a = 0, alpha = 0 in paper_7dof.yaml)."""
    sysm = variant.system
    link = variant.payload                                # p_load = [0, 1.725, 0] in link7
    assert link.frame == 'link7' and np.allclose(link.com, [0.0, 1.725, 0.0])
    raw = Payload(link.mass, link.principal_inertia, [0.0, 1.725, -1.2],
                  coefficients=link.coefficients)
    ee = sysm.payload_in_last_link(raw, 'ee_link')
    assert ee.frame == 'ee_link' and np.allclose(ee.com, link.com, atol=1e-15)
    _same_body(_fused(sysm, ee), _fused(sysm, link))
    task = variant.task(variant.configuration('A'), dt=1.0)
    lam = [evaluate_mlcc(TrajectoryTracker(sysm, task, variant.limits), p,
                         variant.search).lambda_max for p in (link, ee)]
    assert lam[0] == lam[1] > 0.0   # the same body: the same search, step by step


def test_payload_in_a_rotated_tool_frame():
    """A tool frame turned 90 deg about z and 0.1 m out: p_n = Rz p_F + t, R_n = Rz R_F."""
    text = (MODELS / 'smallsat_6dof.urdf').read_text().replace(
        '<origin xyz="0 0 0.10000000000000001" rpy="0 -0 0"/>\n  </joint>\n  <link '
        'name="gripper_tcp"/>', '<origin xyz="0 0 0.1" rpy="0 0 1.5707963267948966"/>\n  '
        '</joint>\n  <link name="gripper_tcp"/>')
    assert 'rpy="0 0 1.5707963267948966"' in text
    sc = load_scenario('smallsat_6dof', text)
    sysm = sc.system
    r90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rot_f = rx(math.radians(30.0))
    com_f = np.array([0.2, 0.0, 0.15])
    tool = sysm.payload_in_last_link(Payload(80.0, [9.0, 7.0, 5.0], com_f, rot_f), 'gripper_tcp')
    hand = sysm.payload_in_last_link(Payload(80.0, [9.0, 7.0, 5.0], [0.0, 0.2, 0.25],
                                             r90 @ rot_f), 'link6')
    assert np.allclose(tool.com, [0.0, 0.2, 0.25], atol=1e-12)
    assert np.allclose(tool.inertia_matrix_of(1.0), hand.inertia_matrix_of(1.0), atol=1e-12)
    _same_body(_fused(sysm, tool, 1.0), _fused(sysm, hand, 1.0))


@pytest.mark.parametrize('frame,reason', [
    ('nope', "no frame 'nope' in the model"), ('universe', 'is the inertial frame'),
    ('base_link', 'is on the base'), ('link3', "moves with joint 'joint3'")])
def test_wrong_payload_frames_are_refused(variant, frame, reason):
    with pytest.raises(PayloadError) as err:
        variant.system.payload_in_last_link(variant.payload, frame)
    msg = str(err.value)
    assert msg.startswith('payload.frame: ') and reason in msg
    assert msg.endswith("frames on the last link: ['link7', 'ee', 'ee_link']")


def test_scenario_payload_frame(tmp_path):
    f = tmp_path / 'ee_payload.yaml'
    f.write_text(f'inherit: {CONFIG / "variant_base_inertia.yaml"}\nscenario: ee_payload\n'
                 'payload:\n  frame: ee_link\n  com: [0.0, 1.725, -1.2]\n')
    sc = load_scenario(f)
    assert sc.payload.frame == 'ee_link' and np.allclose(sc.payload.com, [0.0, 1.725, 0.0])
    f.write_text(f'inherit: {CONFIG / "variant_base_inertia.yaml"}\npayload:\n  frame: link2\n')
    with pytest.raises(PayloadError, match="payload.frame: frame 'link2' moves with joint"):
        load_scenario(f)


def test_robot_description_without_the_scenario_payload_frame_uses_its_last_link():
    text = chaser_text().replace('"link6"', '"wrist_link"')
    sc = load_scenario('smallsat_6dof', text, 'EE_Link')
    assert sc.payload.frame == 'wrist_link' and np.allclose(sc.payload.com, [0.0, 0.0, 0.25])
    assert any("names 'link6', which this model cannot use" in n for n in sc.notes)


# --- goals relative to the start pose ------------------------------------------------------------
def test_scenario_ee_displacement(tmp_path, variant):
    f = tmp_path / 'move.yaml'
    f.write_text(f'inherit: {CONFIG / "variant_base_inertia.yaml"}\n'
                 'task:\n  ee_displacement: [1.0, 0.0, -0.5, 0.1, 0.0, 0.0]\n')
    sc = load_scenario(f)
    for name in ('A', 'B'):
        q = sc.configuration(name)
        start = variant.system.ee_pose(variant.system.configuration(q))
        goal = sc.task(q).ee_pose_des
        assert np.allclose(goal.translation, start.translation + [1.0, 0.0, -0.5], atol=1e-12)
        assert np.allclose(goal.rotation, rz(0.1) @ start.rotation, atol=1e-12)
    assert sc.task(sc.configuration('A'), ee_pose_des=variant.ee_pose_des).ee_pose_des \
        .isApprox(variant.ee_pose_des)               # an explicit goal still wins
    f.write_text(f'inherit: {CONFIG / "variant_waypoints.yaml"}\n'
                 'task:\n  ee_displacement: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n')
    with pytest.raises(TaskError, match='task.ee_displacement: exclusive with task.ee_trajectory'):
        load_scenario(f)


def test_displaced_is_a_rotation_about_inertial_axes_at_the_end_effector():
    start = pin.SE3(ry(0.4), np.array([1.0, 2.0, 3.0]))
    goal = displaced(start, pin.SE3(rz(math.pi / 2), np.array([0.5, 0.0, 0.0])))
    assert np.allclose(goal.translation, [1.5, 2.0, 3.0])
    assert np.allclose(goal.rotation, rz(math.pi / 2) @ ry(0.4))


def test_first_waypoint_error_gives_the_start_pose(variant):
    sysm = variant.system
    start = sysm.ee_pose(sysm.configuration(variant.configuration('A')))
    off = pin.SE3(start.rotation, start.translation + [0.05, 0.0, 0.0])
    traj = EeTrajectory.from_poses([0.0, 10.0], [off, off])
    with pytest.raises(TaskError) as err:
        traj.check_start(start, 'the end-effector pose of task.q_ini')
    msg = str(err.value)
    assert 'point 0 is 0.05 m' in msg
    pose = yaml.safe_load(msg[msg.index('{position'):])
    p, o = pose['position'], pose['orientation']
    assert np.allclose([p['x'], p['y'], p['z']], start.translation, atol=1e-5)
    quat = pin.Quaternion(o['w'], o['x'], o['y'], o['z']).normalized()
    assert np.linalg.norm(pin.log3(quat.toRotationMatrix().T @ start.rotation)) < 1e-5
    assert pose_text(start) in msg


# --- the TF link tree ----------------------------------------------------------------------------
def _compose(transforms):
    world = {}
    for parent, child, m in transforms:              # parents come first
        world[child] = m if parent == 'inertial' else world[parent] * m
    return world


@pytest.mark.parametrize('which', ['paper', 'chaser'])
def test_link_tree_matches_an_independent_urdf_kinematics(which, variant, chaser):
    sc = variant if which == 'paper' else chaser
    text = robot_description_text(sc.model_file) if which == 'paper' else chaser_text()
    sysm = sc.system
    tree = LinkTree.from_urdf(text, sysm)
    assert tree.root == 'base_link' and tree.skipped == []
    static = tree.static_transforms(sysm)
    assert {(p, c) for p, c, _ in static} == (
        {('link7', 'ee_link')} if which == 'paper'
        else {('link6', 'EE_Link'), ('base_link', 'camera_link')})
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = rng.uniform(-2.0, 2.0, sysm.n)
        base = pin.SE3(rz(rng.uniform(-3, 3)) @ rx(rng.uniform(-1, 1)), rng.uniform(-5, 5, 3))
        world = _compose(tree.moving_transforms(sysm, q, base) + static)
        ref = urdf_link_poses(text, dict(zip(sysm.joint_names, q, strict=True)),
                              base.rotation, base.translation)
        assert set(world) == set(ref)
        for link, (rot, pos) in ref.items():
            assert np.allclose(world[link].rotation, rot, atol=1e-12), link
            assert np.allclose(world[link].translation, pos, atol=1e-9), link
        ee = sysm.ee_frame_name
        assert world[ee].isApprox(sysm.ee_pose(sysm.configuration(q, base)), 1e-12)


def test_end_effector_override_moves_the_payload_to_the_new_last_link():
    """An operator's end_effector_frame on an earlier link: the scenario's payload frame (on the
    old last link) cannot be used, so the payload is read in the new last link, with a note."""
    sc = load_scenario('smallsat_6dof', '', 'link5')
    assert sc.payload.frame == sc.system.last_link_frame
    assert any("names 'link6', which this model cannot use" in n for n in sc.notes)
    with pytest.raises(ValueError, match='payload.frame'):
        sc.system.payload_in_last_link(sc.payload, 'link6')


def test_describe_shows_the_payload_at_lambda_one_in_both_frames(variant):
    """Issue #35 F16: CoM and inertia of the payload; inertial values by Pinocchio's own
    transform of the spatial inertia (second formulation), the last-link ones from the YAML."""
    s = describe_robot(variant, configuration='B')
    cfg = yaml.safe_load((CONFIG / 'paper.yaml').read_text())['payload']
    p = variant.payload
    np.testing.assert_allclose(s.payload_com_last_link, p.com, atol=0)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(s.payload_inertia_last_link)),
                               np.sort(np.asarray(cfg['principal_inertia'], dtype=float)
                                       * p.c_of(1.0)), rtol=1e-12)
    sysm = variant.system
    data = sysm.model.createData()
    pin.forwardKinematics(sysm.model, data, sysm.configuration(s.q, s.base_pose))
    world = data.oMi[sysm.last_joint].act(p.inertia_of(1.0))
    np.testing.assert_allclose(s.payload_com_inertial, world.lever, atol=1e-9)
    np.testing.assert_allclose(s.payload_inertia_inertial, world.inertia, rtol=1e-9, atol=1e-6)
    assert s.payload_mass == pytest.approx(p.mass_of(1.0))

