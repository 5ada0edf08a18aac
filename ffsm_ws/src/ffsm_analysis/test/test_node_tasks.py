"""Waypoint tasks, the optional constraints and redundancy schemes through the ROS interfaces."""

from pathlib import Path

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Quaternion, Transform, Twist
import numpy as np
import pinocchio as pin
import pytest
from ros_graph import call, ros_graph, run_action
from test_waypoints import shifted, three_points
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.constraints import ConstraintLimits
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.nodes.conversions import sec_to_duration
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.action import AnalyzeCapacity
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import BindingConstraint, FamilyLimit, MlccResult, PsoSettings
from ffsm_msgs.msg import ConstraintLimits as LimitsMsg
from ffsm_msgs.srv import EvaluateMlcc, PlanMotion

SCENARIO = 'variant_base_inertia'
DT = 1.0


@pytest.fixture(scope='module')
def sc():
    return load_scenario(SCENARIO)


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('tasks'), namespace='ffsm_tasks') as g:
        yield g


def traj_msg(traj, velocities=None) -> MultiDOFJointTrajectory:
    msg = MultiDOFJointTrajectory(joint_names=['ee'])
    for i, t in enumerate(traj.times):
        tf = Transform()
        tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in
                                                                 traj.positions[i])
        qq = pin.Quaternion(traj.rotations[i])
        tf.rotation = Quaternion(x=qq.x, y=qq.y, z=qq.z, w=qq.w)
        pt = MultiDOFJointTrajectoryPoint(transforms=[tf], time_from_start=sec_to_duration(t))
        if velocities is not None:
            tw = Twist()
            tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in velocities[i, :3])
            tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in velocities[i, 3:])
            pt.velocities = [tw]
        msg.points.append(pt)
    return msg


def _request(traj_or_msg, named='A', cls=EvaluateMlcc):
    req = cls.Request()
    if cls is EvaluateMlcc:
        req.include_motion = True
    req.task.named_configuration = named
    req.task.control_period = Duration(sec=int(DT))
    req.task.ee_trajectory = (traj_or_msg if isinstance(traj_or_msg, MultiDOFJointTrajectory)
                              else traj_msg(traj_or_msg))
    return req


def _mlcc(ros, req):
    return call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result


def test_three_waypoint_trajectory_answers_over_the_whole_path(ros, sc):
    q = sc.configuration('A')
    traj = three_points(sc, q)
    res = _mlcc(ros, _request(traj))
    assert res.error_code == MlccResult.NONE, res.error_msg
    core = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(q, ee_trajectory=traj, dt=DT),
                                           sc.limits), sc.payload, sc.search)
    assert res.competent and res.lambda_max == pytest.approx(core.lambda_max, abs=1e-12)
    pts = res.motion.joint_trajectory.points
    assert pts[-1].time_from_start.sec == 80 and res.motion.complete
    # Without q_ini or a named configuration the IK target is the first waypoint.
    ik = _mlcc(ros, _request(traj, named=''))
    assert ik.error_code == MlccResult.NONE, ik.error_msg
    start = sc.system.ee_pose(sc.system.configuration(np.asarray(ik.q_ini), sc.base_pose_ini))
    assert np.linalg.norm(start.translation - traj.positions[0]) < 2e-3
    # Given knot velocities reach the core too (planner path: PlanMotion).
    vel = np.zeros((3, 6))
    vel[1, :3] = [0.01, -0.01, 0.0]
    plan = call(ros, PlanMotion, ros['ns'] + '/plan_motion',
                _request(traj_msg(traj, vel), cls=PlanMotion))
    assert plan.error_code == 0 and plan.motion.complete


def _bad(mutate):
    def build(traj):
        msg = traj_msg(traj)
        mutate(msg)
        return msg
    return build


@pytest.mark.parametrize('build, match', [
    (_bad(lambda m: m.points.pop()) , None),                 # 2 points: still fine
    (_bad(lambda m: m.points.__delitem__(slice(1, None))), 'needs at least 2 points'),
    (_bad(lambda m: setattr(m.points[2], 'time_from_start', Duration(sec=40))),
     'point 2: time_from_start'),
    (_bad(lambda m: setattr(m.points[1].transforms[0].translation, 'x', float('nan'))),
     'point 1 translation'),
    (_bad(lambda m: setattr(m.points[1].transforms[0].rotation, 'w', 3.0)),
     'point 1 rotation: quaternion must have unit norm'),
    (_bad(lambda m: m.joint_names.append('other')), 'ee_trajectory.joint_names'),
    (_bad(lambda m: setattr(m.points[0], 'accelerations', [Twist()])),
     'point 0: accelerations'),
    (_bad(lambda m: setattr(m.points[1], 'velocities', [Twist()])), 'point 1: velocities'),
])
def test_malformed_trajectories_are_invalid_requests(ros, sc, build, match):
    res = _mlcc(ros, _request(build(three_points(sc, sc.configuration('A')))))
    if match is None:
        assert res.error_code == MlccResult.NONE, res.error_msg
        return
    assert res.error_code == MlccResult.INVALID_REQUEST
    assert 'ee_trajectory' in res.error_msg and match in res.error_msg, res.error_msg


def test_first_point_away_from_the_start_and_exclusive_fields(ros, sc):
    far = shifted(three_points(sc, sc.configuration('A')))
    res = _mlcc(ros, _request(far))
    assert res.error_code == MlccResult.INVALID_REQUEST
    assert 'task.ee_trajectory: point 0 is 0.2 m' in res.error_msg
    req = _request(three_points(sc, sc.configuration('A')))
    req.task.total_time = Duration(sec=80)
    res = _mlcc(ros, req)
    assert res.error_code == MlccResult.INVALID_REQUEST
    assert 'exclusive with task.total_time' in res.error_msg


def test_tight_base_rate_binds_and_is_reported_as_base_rate(ros, sc):
    q = sc.configuration('B')
    free = TrajectoryTracker(sc.system, sc.task(q, dt=DT), sc.limits).simulate(
        sc.payload, 0.3, early_exit=False)
    limit = 0.5 * float(np.linalg.norm(free.base_velocity()[:, 3:], axis=1).max())
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'B'
    req.task.control_period = Duration(sec=int(DT))
    req.limits = [LimitsMsg(base_rate_max=limit)]
    res = _mlcc(ros, req)
    assert res.error_code == 0, res.error_msg
    assert res.binding.kind == BindingConstraint.KIND_BASE_RATE
    assert res.binding.kind_name == 'base_rate' and res.binding.name == '|w_b|'
    assert res.binding.limit == limit and res.binding.value <= limit
    assert 0.0 <= res.margins.base_rate <= limit
    core = evaluate_mlcc(TrajectoryTracker(
        sc.system, sc.task(q, dt=DT),
        ConstraintLimits(**{**sc.limits.__dict__, 'base_rate_max': limit})),
        sc.payload, sc.search)
    assert res.lambda_max == core.lambda_max
    # Off by default: the margin says "no limit", not "at the boundary".
    plain = _mlcc(ros, _request(three_points(sc, sc.configuration('A'))))
    assert plain.margins.base_rate > 1e300 and plain.margins.ee_position_error > 1e300


def test_generic_family_limits_and_margins_over_the_service(ros, sc):
    """``ConstraintLimits.family_limits`` (a limit field by name) equals the named field; an
    unknown name is INVALID_REQUEST naming the entry, and the node keeps serving; the margins'
    ``families`` list every active family (the named margin fields agree)."""
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'B'
    req.task.control_period = Duration(sec=int(DT))
    req.limits = [LimitsMsg(base_rate_max=0.001)]
    named = _mlcc(ros, req)
    req.limits = [LimitsMsg(family_limits=[FamilyLimit(name='base_rate_max', values=[0.001])])]
    generic = _mlcc(ros, req)
    assert generic.error_code == 0, generic.error_msg
    assert generic.lambda_max == named.lambda_max
    assert generic.binding.kind == named.binding.kind == BindingConstraint.KIND_BASE_RATE
    fams = {f.name: f for f in generic.margins.families}
    assert list(fams) == ['joint_rate', 'joint_angle', 'base_attitude', 'joint_torque',
                          'base_rate']
    assert fams['base_rate'].kind == BindingConstraint.KIND_BASE_RATE
    for name in fams:
        assert fams[name].margin == getattr(generic.margins, name), name
        assert fams[name].margin == pytest.approx(min(fams[name].margins), abs=0.0)
    req.limits = [LimitsMsg(family_limits=[FamilyLimit(name='base_rat_max', values=[0.1])])]
    bad = _mlcc(ros, req)
    assert bad.error_code == MlccResult.INVALID_REQUEST
    assert 'limits.family_limits[0].name' in bad.error_msg and 'base_rat_max' in bad.error_msg
    req.limits = [LimitsMsg(family_limits=[FamilyLimit(name='base_rate_max', values=[0.001])])]
    assert _mlcc(ros, req).lambda_max == named.lambda_max           # still serving


def test_redundancy_scheme_from_the_request(ros, sc):
    q = sc.configuration('A')
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'A'
    req.task.control_period = Duration(sec=int(DT))
    req.task.redundancy_resolution = 'kinetic_energy'
    req.task.redundancy_gain = 0.3
    res = _mlcc(ros, req)
    assert res.error_code == 0, res.error_msg
    core = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(
        q, dt=DT, redundancy='kinetic_energy', redundancy_gain=0.3), sc.limits),
        sc.payload, sc.search)
    assert res.lambda_max == core.lambda_max
    req.task.redundancy_resolution = 'pinv'
    bad = _mlcc(ros, req)
    assert bad.error_code == MlccResult.INVALID_REQUEST
    assert 'task.redundancy_resolution' in bad.error_msg
    req.task.redundancy_resolution = 'base_reaction'
    req.task.redundancy_gain = 2.0
    bad = _mlcc(ros, req)
    assert bad.error_code == MlccResult.INVALID_REQUEST and 'redundancy_gain' in bad.error_msg


def test_optimization_and_sweep_with_trajectory_constraint_and_scheme(ros, sc):
    """Item 5: the workers (2 processes) get the waypoint task, the extra limit and the scheme."""
    traj = three_points(sc, sc.configuration('A'))
    task = _request(traj, named='').task
    task.redundancy_resolution = 'kinetic_energy'
    task.redundancy_gain = 0.3
    limits = [LimitsMsg(base_rate_max=0.05)]
    goal = OptimizeAction.Goal(task=task, limits=limits, include_motion=True,
                               pso=[PsoSettings(particles=4, generations=2, workers=2, seed=3)])
    out = run_action(ros, OptimizeAction, ros['ns'] + '/optimize_initial_configuration', goal,
                     timeout=240).result.result
    assert out.error_code == 0, out.error_msg
    start = sc.system.ee_pose(sc.system.configuration(np.asarray(out.q_ini), sc.base_pose_ini))
    assert np.linalg.norm(start.translation - traj.positions[0]) < 2e-3   # IK to waypoint 0
    if out.mlcc.competent:
        assert out.mlcc.motion.joint_trajectory.points[-1].time_from_start.sec == 80
    lim = ConstraintLimits(**{**sc.limits.__dict__, 'base_rate_max': 0.05})
    core = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(
        np.asarray(out.q_ini), dt=DT, ee_trajectory=traj, redundancy='kinetic_energy',
        redundancy_gain=0.3), lim), sc.payload, sc.search)
    assert out.mlcc.lambda_max == pytest.approx(core.lambda_max, abs=1e-12)
    sweep = AnalyzeCapacity.Goal(task=task, limits=limits, configurations=2, seed=1,
                                 lambda_grid_points=3, output_dir='waypoints')
    res = run_action(ros, AnalyzeCapacity, ros['ns'] + '/analyze_capacity', sweep,
                     timeout=240).result
    assert res.error_code == 0, res.error_msg
    assert Path(res.output_dir, 'sweep.json').is_file()
