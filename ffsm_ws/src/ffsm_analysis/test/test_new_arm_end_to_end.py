"""An arm the project has never seen, mounted with node parameters alone, through every service.

Issue #20 "done when": a manufacturer-style 7-DOF arm URDF (written here, unmodified by
anything: a 1.7 kg flange as its root link, CAD-like masses, 4 continuous joints, its own rate
and effort limits) is put on an 800 kg spacecraft by the ``spacecraft_*`` / ``mount_*``
parameters and goes through describe_robot, evaluate_mlcc with ``ee_displacement`` (the payload
given in the tool frame), check_payload_feasibility, IK, the optimization action and the sweep.
The numbers are checked against the core on the same mounted model (a second path: the Python
API, as a notebook would use it).
"""

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Pose
import numpy as np
import pinocchio as pin
import pytest
from ros_graph import call, ros_graph, run_action

from ffsm_analysis.capacity.breakdown import evaluate_capacity
from ffsm_analysis.model.mounting import SpacecraftSpec
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.action import AnalyzeCapacity
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import PayloadSpec, PsoSettings
from ffsm_msgs.srv import (
    CheckPayloadFeasibility,
    DescribeRobot,
    EvaluateMlcc,
    SolveInitialConfiguration,
)

LINKS = [  # (length along the parent axis [m], mass [kg], axis, continuous, effort [N m])
    (0.20, 6.1, 'z', True, 176.0), (0.00, 6.4, 'y', False, 176.0),
    (0.42, 3.9, 'z', True, 110.0), (0.00, 3.3, 'y', False, 110.0),
    (0.40, 2.7, 'z', True, 110.0), (0.00, 1.9, 'y', False, 40.0),
    (0.13, 0.9, 'z', True, 40.0)]
Q0 = [0.1, 0.7, -0.2, -1.3, 0.3, 0.9, 0.0]
MOUNT = {'spacecraft_mass': 800.0, 'spacecraft_inertia': [420.0, 390.0, 300.0],
         'spacecraft_com': [0.0, 0.0, -0.4], 'mount_xyz': [0.6, 0.0, 0.5],
         'mount_rpy': [0.0, 0.0, 0.0]}
PAYLOAD = dict(nominal_mass=60.0, principal_inertia=(2.0, 2.0, 1.5), com=(0.0, 0.0, 0.2))
NS = 'ffsm_new_arm'


def arm_urdf() -> str:
    """A 7-joint arm as a vendor ships it: root link = mounting flange, tool frame tool0."""
    inertial = ('<inertial><origin xyz="0 0 {c}"/><mass value="{m}"/><inertia ixx="{i}" '
                'ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{j}"/></inertial>')
    parts = ['<robot name="vendor_arm_7">',
             '<link name="mount_flange">' + inertial.format(c=0.01, m=1.7, i=0.004, j=0.006)
             + '</link>']
    parent = 'mount_flange'
    for k, (length, mass, axis, continuous, effort) in enumerate(LINKS, start=1):
        link = f'arm_link_{k}'
        parts.append(f'<link name="{link}">' + inertial.format(
            c=0.08, m=mass, i=0.02 * mass, j=0.01 * mass) + '</link>')
        xyz = {'z': '0 0 1', 'y': '0 1 0'}[axis]
        kind = 'continuous' if continuous else 'revolute'
        lim = (f'<limit effort="{effort}" velocity="1.2"/>' if continuous else
               f'<limit lower="-2.4" upper="2.4" effort="{effort}" velocity="1.2"/>')
        parts.append(f'<joint name="joint_{k}" type="{kind}"><parent link="{parent}"/>'
                     f'<child link="{link}"/><origin xyz="0 0 {length if k > 1 else 0.08}"/>'
                     f'<axis xyz="{xyz}"/>{lim}</joint>')
        parent = link
    parts.append('<link name="tool0"/><joint name="tool_joint" type="fixed">'
                 f'<parent link="{parent}"/><child link="tool0"/><origin xyz="0 0 0.15"/>'
                 '</joint></robot>')
    return '\n'.join(parts)


def spec() -> SpacecraftSpec:
    return SpacecraftSpec.from_parameters(MOUNT['spacecraft_mass'], MOUNT['spacecraft_com'],
                                          MOUNT['spacecraft_inertia'], MOUNT['mount_xyz'],
                                          MOUNT['mount_rpy'])


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    shared = dict(MOUNT, robot_description=arm_urdf(), end_effector_frame='tool0')
    with ros_graph('paper', tmp_path_factory.mktemp('new_arm'), namespace=NS,
                   shared=shared) as g:
        yield g


@pytest.fixture(scope='module')
def core():
    """The same mounted model through the Python API."""
    return load_scenario('paper', arm_urdf(), 'tool0', spec())


def _task(msg, displacement=0.3, q_ini=True):
    msg.q_ini = Q0 if q_ini else []
    d = Pose()
    d.position.x = displacement
    d.orientation.w = 1.0
    msg.ee_displacement = [d]
    msg.total_time, msg.accel_time, msg.decel_time = (Duration(sec=20), Duration(sec=5),
                                                      Duration(sec=5))
    msg.control_period = Duration(sec=0, nanosec=100_000_000)
    return msg


def _payload():
    p = PayloadSpec(nominal_mass=PAYLOAD['nominal_mass'], frame='tool0', coeff_x=[0.0, 1.0],
                    coeff_y=[0.0, 1.0], coeff_z=[0.0, 1.0])       # inertia scales with the mass
    p.principal_inertia.x, p.principal_inertia.y, p.principal_inertia.z = PAYLOAD[
        'principal_inertia']
    p.com.x, p.com.y, p.com.z = PAYLOAD['com']
    return [p]


def test_describe_robot_tells_the_user_what_was_built(ros, core):
    res = call(ros, DescribeRobot, f'/{NS}/describe_robot', DescribeRobot.Request(q=Q0))
    assert res.error_code == 0, res.error_msg
    assert [j.type for j in res.joints] == ['continuous', 'revolute'] * 3 + ['continuous']
    assert all(j.qdot_max == pytest.approx(1.2) for j in res.joints)
    # The spacecraft, with the flange bolted to it (a fixed joint: one body), not the flange.
    assert res.base_mass == pytest.approx(800.0 + 1.7)
    assert res.arm_mass == pytest.approx(sum(m for _, m, *_ in LINKS))
    assert not [w for w in res.warnings if 'lighter' in w]       # 800 kg > the 25 kg arm
    assert any('joint_1' in w and 'unbounded' in w for w in res.warnings)   # continuous
    assert res.end_effector_frame == 'tool0'
    fk = core.system.ee_pose(core.system.configuration(np.array(Q0), core.base_pose_ini))
    assert np.allclose([res.ee_pose.position.x, res.ee_pose.position.y,
                        res.ee_pose.position.z], fk.translation, atol=1e-9)


def test_mlcc_feasibility_and_ik_agree_with_the_core(ros, core):
    req = EvaluateMlcc.Request()
    _task(req.task)
    req.payload = _payload()
    res = call(ros, EvaluateMlcc, f'/{NS}/evaluate_mlcc', req).result
    assert res.error_code == 0, res.error_msg
    sysm = core.system
    start = sysm.ee_pose(sysm.configuration(np.array(Q0), core.base_pose_ini))
    goal = pin.SE3(start.rotation, start.translation + np.array([0.3, 0.0, 0.0]))
    task = core.task(np.array(Q0), ee_pose_des=goal, total_time=20.0, accel_time=5.0,
                     decel_time=5.0, dt=0.1)
    linear = (np.array([0.0, 1.0]),) * 3
    payload = sysm.payload_in_last_link(Payload(PAYLOAD['nominal_mass'],
                                                PAYLOAD['principal_inertia'], PAYLOAD['com'],
                                                coefficients=linear), 'tool0')
    expect = evaluate_capacity(TrajectoryTracker(sysm, task, core.limits), payload, core.search)
    assert res.lambda_max == expect.lambda_max and res.payload_frame == 'tool0'
    # Nothing about the model; the paper's attitude limit and tolerances (paper.yaml, shipped
    # for the paper's arm) are said, not applied silently (issue #35, F4).
    assert [w for w in res.warnings if 'shipped scenario' not in w] == []
    assert any('base_attitude_max_deg' in w for w in res.warnings)
    assert [c.kind_name for c in res.family_limits] == [c.name for c in expect.family_limits]
    assert res.binding.kind == int(expect.binding.kind)
    assert res.min_singular_value == pytest.approx(expect.singularity.min_singular_value,
                                                   rel=1e-9)
    feas = CheckPayloadFeasibility.Request(payload=_payload(), payload_lambda=res.lambda_max)
    _task(feas.task)
    out = call(ros, CheckPayloadFeasibility, f'/{NS}/check_payload_feasibility', feas).result
    assert out.error_code == 0 and out.feasible, out.error_msg
    ik = call(ros, SolveInitialConfiguration, f'/{NS}/solve_initial_configuration',
              SolveInitialConfiguration.Request(
                  ee_pose=[_pose(start)], q_seed=list(np.array(Q0) + 0.05)))
    assert ik.success, ik.error_msg
    reached = sysm.ee_pose(sysm.configuration(np.array(ik.q_ini), core.base_pose_ini))
    assert np.linalg.norm(reached.translation - start.translation) < 1e-3


def _pose(m: pin.SE3) -> Pose:
    p = Pose()
    p.position.x, p.position.y, p.position.z = (float(v) for v in m.translation)
    q = pin.Quaternion(m.rotation)
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = q.x, q.y, q.z, q.w
    return p


def test_optimization_and_sweep_on_the_mounted_arm(ros, core):
    sysm = core.system
    start = sysm.ee_pose(sysm.configuration(np.array(Q0), core.base_pose_ini))
    goal = OptimizeAction.Goal(payload=_payload())
    _task(goal.task, q_ini=False)
    goal.task.ee_pose_ini = [_pose(start)]
    goal.pso = [PsoSettings(particles=3, generations=2, workers=1, seed=7)]
    res = run_action(ros, OptimizeAction, f'/{NS}/optimize_initial_configuration', goal,
                     timeout=300).result.result
    assert res.error_code == 0, res.error_msg
    assert res.generations_done == 2 and res.mlcc.family_limits and res.mlcc.summary
    reached = sysm.ee_pose(sysm.configuration(np.array(res.q_ini), core.base_pose_ini))
    assert np.linalg.norm(reached.translation - start.translation) < 1e-3    # the IK target
    sweep = AnalyzeCapacity.Goal(configurations=2, seed=3, lambda_grid_points=3,
                                 output_dir='new_arm', payload=_payload())
    _task(sweep.task, q_ini=False)
    sweep.task.ee_pose_ini = [_pose(start)]
    out = run_action(ros, AnalyzeCapacity, f'/{NS}/analyze_capacity', sweep,
                     timeout=300).result
    assert out.error_code == 0, out.error_msg
    assert out.configurations_done == 2
    assert [w for w in out.warnings if 'shipped scenario' not in w] == []     # issue #35, F4
