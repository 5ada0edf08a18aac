"""Through ROS: describe_robot, goals relative to the start pose, payload frames, pose hints in
errors, include_motion, and the planner's TF tree (in-process graph).

Independent evidence: the paper's printed x_e_ini, quaternions multiplied out by hand, the core
called directly on separately loaded scenarios, and the URDF kinematics of ``test_describe``
(written from the URDF rules, without Pinocchio) for every link on /tf.
"""

import math
from pathlib import Path
import threading
import time

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose, Quaternion, Transform, Vector3
import numpy as np
import pinocchio as pin
import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_graph import DISCOVERY_S, call, ros_graph, run_action, wait_for
from test_describe import rz, urdf_link_poses
from trajectory_msgs.msg import (
    JointTrajectory,
    MultiDOFJointTrajectory,
    MultiDOFJointTrajectoryPoint,
)
import yaml

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.model.scene import robot_description_text
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.nodes.analysis_node import LATCHED
from ffsm_analysis.nodes.planner_node import TF_QOS, PlannerNode
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.scenario.describe import describe_robot
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import ConstraintLimits, MlccResult, PayloadSpec, PsoSettings
from ffsm_msgs.srv import CheckPayloadFeasibility, DescribeRobot, EvaluateMlcc, PlanMotion

try:
    from tf2_msgs.msg import TFMessage
except ImportError:                       # the wheel path without `make cli`
    TFMessage = None

needs_tf = pytest.mark.skipif(
    TFMessage is None, reason='tf2_msgs is not installed (ROS: the tf2_msgs package; wheel '
    'path: make cli / make test install it from ../shared/ros2cli into ffsm_ws/build/ros2cli)')

SCENARIO = 'variant_base_inertia'
# tf2_ros' static listener: transient local with room for one latched message per broadcaster
# (depth 1 would keep only the last of several planners' latched /tf_static messages).
TF_STATIC_LISTENER = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
MODELS = Path(__file__).resolve().parents[1] / 'models'
FLOAT_MAX = 1.7976931348623157e308
DT = Duration(sec=1)


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('output_root')) as graph:
        yield graph


@pytest.fixture(scope='module')
def sc():
    return load_scenario(SCENARIO)


def _describe(ros, ns='/ffsm', **fields):
    return call(ros, DescribeRobot, f'{ns}/describe_robot', DescribeRobot.Request(**fields))


def _pose(p) -> pin.SE3:
    q = pin.Quaternion(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z)
    return pin.SE3(q.normalized().toRotationMatrix(),
                   np.array([p.position.x, p.position.y, p.position.z]))


def _yaml_pose(text: str) -> pin.SE3:
    """The first '{position: ..., orientation: ...}' of an error message."""
    d = yaml.safe_load(text[text.index('{position'):text.index('}}') + 2])
    return _pose(Pose(position=Point(**d['position']), orientation=Quaternion(**d['orientation'])))


def _qmul(a, b):
    """Hamilton product (x, y, z, w), by hand."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


# --- describe_robot ------------------------------------------------------------------------------
def test_describe_robot_paper_model(ros, sc):
    r = _describe(ros)
    assert r.error_code == 0, r.error_msg
    core = describe_robot(sc)
    assert [j.name for j in r.joints] == sc.system.joint_names
    assert [j.type for j in r.joints] == ['revolute'] * 7
    for j in r.joints:
        assert (j.q_min, j.q_max) == pytest.approx((-math.pi, math.pi))
        assert j.qdot_max == pytest.approx(math.radians(1.0)) and j.tau_max == 500.0
        assert j.qdot_max_source == j.tau_min_source == 'scenario'
    assert list(r.link_masses) == core.link_masses and r.base_mass == 7.5e4
    assert r.arm_mass == pytest.approx(305.0) and r.payload_mass == 3.0e4
    assert (r.payload_frame, r.last_link_frame, r.end_effector_frame) == (
        'link7', 'link7', 'ee_link')
    assert r.configuration == 'A' and np.allclose(r.q, sc.configuration('A'))
    # The paper's x_e_ini for configuration A (Sec. 5.2, printed to 0.01 m / 0.01 rad).
    ee = _pose(r.ee_pose)
    assert np.allclose(ee.translation, [-4.55, -6.7, 7.85], atol=2e-3)
    assert np.allclose(r.ee_pose_vector, [-4.55, -6.7, 7.85, 1.5, 0.0, -3.0], atol=2e-3)
    assert r.euler_convention.startswith('ZYX') and list(r.warnings) == []
    b = _describe(ros, named_configuration='B', q=[])
    assert b.configuration == 'B' and np.allclose(b.q, sc.configuration('B'))
    base = Pose(position=Point(x=1.0), orientation=Quaternion(w=1.0))
    moved = _describe(ros, q=list(sc.configuration('B')), base_pose=[base])
    assert moved.configuration == '' and moved.base_pose.position.x == 1.0
    assert moved.ee_pose.position.x == pytest.approx(b.ee_pose.position.x + 1.0, abs=1e-12)


@pytest.mark.parametrize('fields,error', [
    ({'q': [0.0] * 3}, 'q: expected 7 values'),
    ({'q': [0.0, math.nan] + [0.0] * 5}, 'q: values must be finite'),
    ({'q': [0.0, 0.0, 4.0] + [0.0] * 4}, "q: joint 'joint3' = 4 rad is outside its limits"),
    ({'named_configuration': 'Z'}, "named_configuration: unknown 'Z'"),
    ({'named_configuration': 'Z' * 300}, 'named_configuration: at most 256 characters'),
    ({'q': [0.0] * 100_000}, 'q: expected 7 values, got 100000'),
    ({'base_pose': [Pose(orientation=Quaternion(w=0.0))]},
     'base_pose.orientation: quaternion must have unit norm'),
])
def test_describe_robot_bad_requests(ros, fields, error):
    r = _describe(ros, **fields)
    assert r.error_code == r.INVALID_REQUEST and r.error_msg.startswith(error), r.error_msg
    assert _describe(ros).error_code == 0                # and the node keeps serving


def test_describe_answers_while_mlcc_computes(ros):
    """Event order (as for IK): describe_robot returns while two queued long MLCC calls run."""
    cli = ros['client'].create_client(EvaluateMlcc, '/ffsm/evaluate_mlcc')
    assert cli.wait_for_service(timeout_sec=DISCOVERY_S)
    slow = []
    for c in ('A', 'B'):
        req = EvaluateMlcc.Request()
        req.task.named_configuration = c
        req.task.control_period = Duration(sec=0, nanosec=20_000_000)
        slow.append(cli.call_async(req))
    time.sleep(0.02)
    assert _describe(ros).error_code == 0
    assert not slow[1].done(), 'describe_robot should return while the MLCC calls still run'
    deadline = time.monotonic() + 300
    while not all(f.done() for f in slow):
        assert time.monotonic() < deadline
        time.sleep(0.01)


def _chaser_text():
    return (MODELS / 'chaser_6dof_thirdparty.urdf').read_text()


def _chaser_limits():
    return [ConstraintLimits(qdot_max=[0.1] * 6, tau_min=[-60.0] * 6, tau_max=[60.0] * 6)]


@pytest.fixture(scope='module')
def chaser(tmp_path_factory):
    shared = {'robot_description': _chaser_text(), 'end_effector_frame': 'EE_Link'}
    with ros_graph('smallsat_6dof', tmp_path_factory.mktemp('chaser'), namespace='ffsm_chaser',
                   shared=shared) as graph:
        yield graph


def test_describe_robot_on_a_robot_description(chaser):
    r = _describe(chaser, '/ffsm_chaser')
    assert r.error_code == 0, r.error_msg
    assert r.model_source == 'robot_description' and r.end_effector_frame == 'EE_Link'
    assert [j.name for j in r.joints] == [f'Joint_{i}' for i in range(1, 7)]
    assert [j.type for j in r.joints] == ['continuous', 'revolute', 'revolute', 'continuous',
                                          'revolute', 'continuous']
    for j in r.joints:          # every limit a 1e9 placeholder: unbounded, float64 max, no inf
        assert j.unbounded and (j.q_min, j.q_max) == (-FLOAT_MAX, FLOAT_MAX)
        assert (j.qdot_max, j.tau_min, j.tau_max) == (FLOAT_MAX, -FLOAT_MAX, FLOAT_MAX)
        assert {j.q_min_source, j.qdot_max_source, j.tau_max_source} == {'urdf'}
    assert 'EE_Link' in r.frame_names and 'camera_link' in r.frame_names
    assert r.base_mass == 1600.0 and r.link_names[0] == 'base_link'
    assert any(w.startswith('limits.tau_max: joints') for w in r.warnings)
    sc = load_scenario('smallsat_6dof', _chaser_text(), 'EE_Link')
    ee = sc.system.ee_pose(sc.system.configuration(sc.configuration('A')))
    assert _pose(r.ee_pose).isApprox(ee, 1e-12)


def test_payload_frame_through_the_services(chaser):
    """The same 400 kg body given in EE_Link (0.1 m out along z of link6) and in link6."""
    def mlcc(frame, z):
        req = EvaluateMlcc.Request(limits=_chaser_limits(), payload=[PayloadSpec(
            frame=frame, nominal_mass=400.0, principal_inertia=Vector3(x=40.0, y=40.0, z=30.0),
            com=Point(z=z))])
        req.task.named_configuration = 'A'
        req.task.control_period = DT
        return call(chaser, EvaluateMlcc, '/ffsm_chaser/evaluate_mlcc', req).result

    link, tip, dft = mlcc('link6', 0.25), mlcc('EE_Link', 0.15), mlcc('', 0.25)
    assert link.error_code == tip.error_code == dft.error_code == 0, link.error_msg
    assert (link.payload_frame, tip.payload_frame, dft.payload_frame) == (
        'link6', 'EE_Link', 'link6')                     # smallsat_6dof: payload.frame link6
    assert link.lambda_max == tip.lambda_max == dft.lambda_max > 0.0
    assert link.payload_inertia.com.z == pytest.approx(tip.payload_inertia.com.z, abs=1e-12)
    bad = mlcc('camera_link', 0.1)
    assert bad.error_code == MlccResult.INVALID_REQUEST
    assert bad.error_msg.startswith("payload.frame: 'camera_link' is on the base")
    assert "['Joint_6', 'link6', 'tcp_mount', 'EE_Link', 'ee']" in bad.error_msg
    req = CheckPayloadFeasibility.Request(limits=_chaser_limits(), payload_lambda=0.1,
                                          payload=[PayloadSpec(frame='EE_Link')])
    req.task.named_configuration = 'A'
    req.task.control_period = DT
    feas = call(chaser, CheckPayloadFeasibility, '/ffsm_chaser/check_payload_feasibility',
                req).result
    assert feas.error_code == 0 and feas.payload_frame == 'EE_Link'


# --- goals relative to the start pose ------------------------------------------------------------
def _mlcc(ros, **task):
    req = EvaluateMlcc.Request()
    req.task.control_period = DT
    for k, v in task.items():
        setattr(req.task, k, v)
    return call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc', req).result


def test_ee_displacement_equals_the_explicit_goal(ros, sc):
    start = _describe(ros, named_configuration='B').ee_pose
    half = 0.05                                       # 0.1 rad about inertial z
    d = Pose(position=Point(x=1.0, z=-0.5),
             orientation=Quaternion(z=math.sin(half), w=math.cos(half)))
    o = start.orientation
    x, y, z, w = _qmul((0.0, 0.0, math.sin(half), math.cos(half)), (o.x, o.y, o.z, o.w))
    goal = Pose(position=Point(x=start.position.x + 1.0, y=start.position.y,
                               z=start.position.z - 0.5),
                orientation=Quaternion(x=x, y=y, z=z, w=w))
    rel = _mlcc(ros, named_configuration='B', ee_displacement=[d])
    explicit = _mlcc(ros, named_configuration='B', ee_pose_des=[goal])
    assert rel.error_code == explicit.error_code == 0, rel.error_msg + explicit.error_msg
    assert rel.lambda_max == explicit.lambda_max and rel.binding.kind == explicit.binding.kind
    assert rel.evaluations == explicit.evaluations
    # An independent core run with the goal built by hand from the printed numbers.
    task = sc.task(sc.configuration('B'), dt=1.0, ee_pose_des=_pose(goal))
    core = evaluate_mlcc(TrajectoryTracker(sc.system, task, sc.limits), sc.payload, sc.search)
    assert rel.lambda_max == core.lambda_max


def test_ee_displacement_errors(ros):
    d = Pose(position=Point(x=1.0), orientation=Quaternion(w=1.0))
    r = _mlcc(ros, named_configuration='A', ee_displacement=[d], ee_pose_des=[d])
    assert r.error_code == 1 and r.error_msg.startswith(
        'task.ee_displacement: exclusive with task.ee_pose_des')
    traj = MultiDOFJointTrajectory(joint_names=['ee'], points=[
        MultiDOFJointTrajectoryPoint(transforms=[Transform()], time_from_start=Duration(sec=t))
        for t in (0, 10)])
    r = _mlcc(ros, named_configuration='A', ee_displacement=[d], ee_trajectory=traj)
    assert r.error_code == 1 and r.error_msg.startswith(
        'task.ee_displacement: exclusive with task.ee_trajectory')
    r = _mlcc(ros, named_configuration='A', ee_displacement=[Pose(orientation=Quaternion(w=0.0))])
    assert r.error_code == 1 and r.error_msg.startswith(
        'task.ee_displacement.orientation: quaternion must have unit norm')
    far = Pose(position=Point(x=100.0), orientation=Quaternion(w=1.0))
    r = _mlcc(ros, named_configuration='A', ee_displacement=[far])
    assert r.error_code == 1 and r.error_msg.startswith('task.ee_displacement: unreachable')
    start = _describe(ros).ee_pose
    assert _yaml_pose(r.error_msg).isApprox(_pose(start), 1e-5)   # the hint: the start pose


def test_pose_errors_give_the_start_pose(ros, sc):
    """First waypoint away from the start, an unreachable or an IK-failing ee_pose_ini."""
    a = _pose(_describe(ros).ee_pose)
    tf = Transform()
    tf.translation.x, tf.translation.y, tf.translation.z = a.translation + [0.05, 0.0, 0.0]
    q = pin.Quaternion(a.rotation)
    tf.rotation = Quaternion(x=q.x, y=q.y, z=q.z, w=q.w)
    traj = MultiDOFJointTrajectory(joint_names=['ee'], points=[
        MultiDOFJointTrajectoryPoint(transforms=[tf], time_from_start=Duration(sec=t))
        for t in (0, 10)])
    r = _mlcc(ros, named_configuration='A', ee_trajectory=traj)
    assert r.error_code == 1 and 'point 0 is 0.05 m' in r.error_msg, r.error_msg
    assert 'the first point must be that pose, {position:' in r.error_msg
    assert _yaml_pose(r.error_msg).isApprox(a, 1e-5)
    far = Pose(position=Point(z=60.0), orientation=Quaternion(w=1.0))
    r = _mlcc(ros, ee_pose_ini=[far])
    assert r.error_code == 1 and r.error_msg.startswith('task.ee_pose_ini: unreachable')
    assert "the end effector of configuration 'A' is at {position:" in r.error_msg
    assert _yaml_pose(r.error_msg).isApprox(a, 1e-5)
    # Within the reach bound but not reached by IK from A in 100 iterations (1.2 m above the
    # shoulder, inside the folded arm; checked with the core: residual 1.7 m): the target and A.
    odd = Pose(position=Point(x=-0.2, z=3.2), orientation=Quaternion(w=1.0))
    r = _mlcc(ros, ee_pose_ini=[odd])
    assert r.error_code == MlccResult.IK_FAILED, r.error_msg
    assert 'for the target {position: {x: -0.2, y: 0, z: 3.2}' in r.error_msg
    assert "the end effector of configuration 'A' is at {position:" in r.error_msg


def test_ee_displacement_in_the_optimization_is_applied_to_the_ik_target(ros, sc):
    """Every particle starts at x_e_ini (IK): the goal is x_e_ini moved 2 m along x."""
    g = OptimizeAction.Goal(include_motion=True, pso=[PsoSettings(particles=2, generations=1,
                                                                  workers=1, seed=2)])
    g.task.control_period = DT
    g.task.ee_displacement = [Pose(position=Point(x=2.0), orientation=Quaternion(w=1.0))]
    out = run_action(ros, OptimizeAction, '/ffsm/optimize_initial_configuration', g,
                     timeout=180).result.result
    assert out.error_code == 0, out.error_msg
    # The core, from the same q_ini, with the goal built by hand: x_e_ini + 2 m along x.
    goal = pin.SE3(sc.ee_pose_ini.rotation, sc.ee_pose_ini.translation + [2.0, 0.0, 0.0])
    task = sc.task(np.array(out.q_ini), dt=1.0, ee_pose_des=goal)
    core = evaluate_mlcc(TrajectoryTracker(sc.system, task, sc.limits), sc.payload, sc.search)
    assert out.mlcc.lambda_max == core.lambda_max
    pts = out.mlcc.motion.joint_trajectory.points
    assert np.allclose(pts[-1].positions, core.motion.q[-1], rtol=0.0, atol=1e-9)


# --- include_motion on the optimization ----------------------------------------------------------
def test_optimization_result_carries_the_motion_only_when_asked(ros):
    def goal(include):
        g = OptimizeAction.Goal(include_motion=include, pso=[PsoSettings(
            particles=2, generations=1, workers=1, seed=5)])
        g.task.control_period = DT
        return g

    small = run_action(ros, OptimizeAction, '/ffsm/optimize_initial_configuration',
                       goal(False)).result.result
    assert small.error_code == 0, small.error_msg
    assert small.mlcc.motion.joint_trajectory.points == []
    # ... but the planner still republishes it on the latched trajectory
    traj = wait_for(ros, JointTrajectory, '/ffsm/joint_trajectory',
                    lambda m: len(m.points) == 81 and np.allclose(m.points[0].positions,
                                                                  small.q_ini))
    assert traj.points
    full = run_action(ros, OptimizeAction, '/ffsm/optimize_initial_configuration',
                      goal(True)).result.result
    assert full.error_code == 0 and len(full.mlcc.motion.joint_trajectory.points) == 81
    assert full.mlcc.lambda_max == small.mlcc.lambda_max            # the same seeded run


# --- TF ------------------------------------------------------------------------------------------
def _collect(ros, topic, qos):
    got = []
    sub = ros['client'].create_subscription(TFMessage, topic, got.append, qos)
    return got, sub


def _static_and_world(static_msgs, moving_msg):
    """Inertial poses of every frame: one /tf message plus the /tf_static transforms."""
    edges = {}
    for m in static_msgs:
        for t in m.transforms:
            edges[t.child_frame_id] = (t.header.frame_id, t.transform)
    for t in moving_msg.transforms:
        edges[t.child_frame_id] = (t.header.frame_id, t.transform)

    def world(frame):
        if frame == 'inertial':
            return pin.SE3.Identity()
        parent, tr = edges[frame]
        p = Pose(position=Point(x=tr.translation.x, y=tr.translation.y, z=tr.translation.z),
                 orientation=tr.rotation)
        return world(parent) * _pose(p)

    return {f: world(f) for f in edges}


def _check_all_links(poses, urdf, sysm, q, base):
    ref = urdf_link_poses(urdf, dict(zip(sysm.joint_names, q, strict=True)), base.rotation,
                          base.translation)
    assert set(poses) == set(ref)
    for link, (rot, pos) in ref.items():
        assert np.allclose(poses[link].rotation, rot, atol=1e-9), link
        assert np.allclose(poses[link].translation, pos, atol=1e-8), link
    core = sysm.ee_pose(sysm.configuration(q, base))      # FreeFloatingManipulator.ee_pose
    assert poses[sysm.ee_frame_name].isApprox(core, 1e-9)


@needs_tf
def test_tf_static_and_the_held_pose(ros, sc):
    static, s1 = _collect(ros, '/tf_static', TF_STATIC_LISTENER)
    moving, s2 = _collect(ros, '/tf', TF_QOS)
    try:
        # Other graphs of this module (the chaser robot) publish /tf and /tf_static as well:
        # keep the paper model's messages (they carry link7).
        def ours(msgs):
            return [m for m in msgs if any(t.child_frame_id in ('link7', 'ee_link')
                                           for t in m.transforms)]

        deadline = time.monotonic() + DISCOVERY_S
        while not (ours(static) and ours(moving)) and time.monotonic() < deadline:
            time.sleep(0.05)                 # the held pose comes every tf_hold_period (1 s)
        static, moving = ours(static), ours(moving)
        assert static and moving, 'no /tf_static or /tf'
        edges = {(t.header.frame_id, t.child_frame_id): t.transform
                 for t in static[-1].transforms}
        assert set(edges) == {('link7', 'ee_link')}
        t = edges[('link7', 'ee_link')].translation          # Tz(d_7 = 1.2 m), paper_7dof.yaml
        assert (t.x, t.y, t.z) == pytest.approx((0.0, 0.0, 1.2), abs=1e-15)
        poses = _static_and_world(static, moving[-1])
        urdf = robot_description_text(sc.model_file)
        # The held pose: configuration A at x_b_ini (nothing published yet), or the end of the
        # last published motion, which is the planner's _held state either way.
        q, base = ros['planner']._held
        _check_all_links(poses, urdf, sc.system, q, base)
    finally:
        ros['client'].destroy_subscription(s1)
        ros['client'].destroy_subscription(s2)


@needs_tf
def test_tf_during_playback_matches_forward_kinematics(ros, sc):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    planner = PlannerNode(context=ros['ctx'], namespace='ffsm_tf', parameter_overrides=[
        Parameter('scenario', value=SCENARIO), Parameter('playback_rate', value=40.0),
        Parameter('tf_hold_period', value=0.0), Parameter('publish_infeasible', value=True)])
    executor = MultiThreadedExecutor(num_threads=2, context=ros['ctx'])
    executor.add_node(planner)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    node = ros['client']
    states, bases = [], []
    subs = [node.create_subscription(JointState, '/ffsm_tf/joint_states', states.append, 100),
            node.create_subscription(PoseStamped, '/ffsm_tf/base_pose', bases.append, 100)]
    static, s1 = _collect(ros, '/tf_static', TF_STATIC_LISTENER)
    moving, s2 = _collect(ros, '/tf', TF_QOS)
    try:
        req = PlanMotion.Request(payload_lambda=0.3, publish=True)
        req.task.named_configuration = 'B'
        req.task.control_period = DT
        req.task.base_pose_ini = [Pose(position=Point(x=2.0, y=-1.0, z=0.5),
                                       orientation=Quaternion(z=math.sin(0.2),
                                                              w=math.cos(0.2)))]
        res = call(ros, PlanMotion, '/ffsm_tf/plan_motion', req)
        assert res.error_code == 0, res.error_msg
        deadline = time.monotonic() + 60
        while len(states) < 81 and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.5)
        static = [m for m in static if any(t.child_frame_id == 'ee_link' for t in m.transforms)]
        assert len(states) >= 81 and static
        by_stamp = {}
        for m in moving:                       # several planners publish /tf: match the stamp
            stamps = {(t.header.stamp.sec, t.header.stamp.nanosec) for t in m.transforms}
            if len(stamps) == 1:
                by_stamp.setdefault(stamps.pop(), m)
        base_by_stamp = {(b.header.stamp.sec, b.header.stamp.nanosec): b for b in bases}
        urdf = robot_description_text(sc.model_file)
        checked = 0
        for js in states[::10] + [states[-1]]:
            key = (js.header.stamp.sec, js.header.stamp.nanosec)
            assert key in by_stamp and key in base_by_stamp, 'a sample without its /tf'
            poses = _static_and_world(static, by_stamp[key])
            base = _pose(base_by_stamp[key].pose)
            _check_all_links(poses, urdf, sc.system, np.array(js.position), base)
            checked += 1
        assert checked >= 9
        # The base of the motion starts where the request put it (the base moves after t0).
        first = _pose(base_by_stamp[(states[0].header.stamp.sec,
                                     states[0].header.stamp.nanosec)].pose)
        assert np.allclose(first.translation, [2.0, -1.0, 0.5], atol=1e-12)
        assert np.allclose(first.rotation, rz(0.4), atol=1e-12)
    finally:
        for s in subs + [s1, s2]:
            node.destroy_subscription(s)
        executor.shutdown()
        planner.destroy_node()
        thread.join(timeout=5)


def test_robot_description_is_latched_for_rviz(ros, sc):
    from std_msgs.msg import String

    msg = wait_for(ros, String, '/ffsm/robot_description')
    assert msg.data == robot_description_text(sc.model_file) and 'ee_link' in msg.data
    assert LATCHED.durability.name == 'TRANSIENT_LOCAL'
