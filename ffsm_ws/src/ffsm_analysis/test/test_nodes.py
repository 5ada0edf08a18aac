"""In-process tests of the analysis and planner nodes through rclpy clients and subscribers."""

import math
import threading
import time

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Pose
import numpy as np
import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter
from ros_graph import DISCOVERY_S, call, ros_graph, wait_for
from trajectory_msgs.msg import JointTrajectory

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.nodes.planner_node import PlannerNode
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.msg import BindingConstraint, MlccResult, PayloadSpec
from ffsm_msgs.srv import (
    CheckPayloadFeasibility,
    EvaluateMlcc,
    PlanMotion,
    SolveInitialConfiguration,
)

SCENARIO = 'variant_base_inertia'


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    # Publishing mechanics of any motion: the operator allows infeasible ones here (the default
    # refusal is test_node_trust.py).
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('output_root'),
                   shared={'publish_infeasible': True}) as graph:
        yield graph


def test_mlcc_service_matches_core_and_is_published(ros):
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'A'
    req.include_motion = True
    res = call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc', req).result
    assert res.error_code == MlccResult.NONE, res.error_msg
    # Second path: the core called directly on an independently loaded scenario.
    sc = load_scenario(SCENARIO)
    core = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(sc.configuration('A')),
                                           sc.limits), sc.payload, sc.search)
    assert res.lambda_max == pytest.approx(core.lambda_max, abs=1e-12)
    assert res.payload_mass == pytest.approx(core.lambda_max * 3.0e4)
    assert res.competent and 0.0 < res.lambda_max < 1.0
    assert res.binding.kind != BindingConstraint.KIND_NONE
    assert np.allclose(res.q_ini, np.radians([-43.64, -30.52, -8.78, -80.62, 95.05, -155.86,
                                              53.02]))
    pts = res.motion.joint_trajectory.points
    assert len(pts) == 801 and np.allclose(pts[0].positions, res.q_ini)
    # Latched result topic, and the planner's latched joint trajectory at lambda_max.
    latched = wait_for(ros, MlccResult, '/ffsm/mlcc_result',
                       lambda m: abs(m.lambda_max - res.lambda_max) < 1e-12)
    assert latched.binding.kind == res.binding.kind
    traj = wait_for(ros, JointTrajectory, '/ffsm/joint_trajectory',
                    lambda m: len(m.points) == 801
                    and np.allclose(m.points[-1].positions, pts[-1].positions))
    assert list(traj.joint_names) == [f'joint{i}' for i in range(1, 8)]


def test_feasibility_service_known_payload(ros):
    req = CheckPayloadFeasibility.Request()
    req.task.named_configuration = 'B'
    req.payload_mass = 3000.0                    # a known 3 t object: lambda = 0.1
    res = call(ros, CheckPayloadFeasibility, '/ffsm/check_payload_feasibility', req).result
    assert res.error_code == 0, res.error_msg
    assert res.feasible and res.payload_lambda == pytest.approx(0.1)
    assert res.first_violation.kind == BindingConstraint.KIND_NONE
    assert res.margins.joint_torque > 0.0 and res.margins.base_attitude > 0.0
    req.payload_mass = 0.0
    req.payload_lambda = 1.0
    res = call(ros, CheckPayloadFeasibility, '/ffsm/check_payload_feasibility', req).result
    assert not res.feasible and res.first_violation.kind != BindingConstraint.KIND_NONE
    assert min(res.margins.joint_torque, res.margins.base_attitude,
               res.margins.joint_rate, res.margins.joint_angle) < 0.0


def test_ik_service(ros):
    req = SolveInitialConfiguration.Request()
    req.q_seed = [0.3, -0.5, 0.8, 1.0, -0.4, 0.6, 0.2]
    res = call(ros, SolveInitialConfiguration, '/ffsm/solve_initial_configuration', req)
    assert res.success and res.error_code == 0 and len(res.q_ini) == 7
    assert res.residual_position < 1e-3
    sc = load_scenario(SCENARIO)
    reached = sc.system.ee_pose_fixed_base(np.array(res.q_ini)).translation
    assert np.allclose(reached, [-4.55, -6.7, 7.85], atol=1e-3)
    far = Pose()
    far.position.x = 40.0
    req.ee_pose = [far]
    res = call(ros, SolveInitialConfiguration, '/ffsm/solve_initial_configuration', req)
    assert not res.success and res.error_code == res.IK_FAILED and res.error_msg


def _task_request(**task_fields):
    req = EvaluateMlcc.Request()
    for k, v in task_fields.items():
        setattr(req.task, k, v)
    return req


@pytest.mark.parametrize('make,field', [
    (lambda: _task_request(q_ini=[0.1, 0.2, 0.3]), 'task.q_ini'),
    (lambda: _task_request(q_ini=[math.nan] * 7), 'task.q_ini'),
    (lambda: _task_request(joint_names=['a'] * 7), 'task.joint_names'),
    (lambda: _task_request(control_period=Duration(sec=-1)), 'task.control_period'),
    (lambda: _task_request(accel_time=Duration(sec=50), decel_time=Duration(sec=50)),
     'accel_time'),
    (lambda: _task_request(control_period=Duration(sec=0, nanosec=300_000_000)),
     'task.control_period'),
    (lambda: _task_request(tracking_mode=7), 'task.tracking_mode'),
    (lambda: _task_request(tracking_mode=2, tracked_quantity=5), 'task.tracked_quantity'),
    (lambda: _task_request(initial_momentum=[1.0, 2.0]), 'task.initial_momentum'),
    (lambda: _task_request(named_configuration='Z'), 'task.named_configuration'),
])
def test_bad_task_requests_are_rejected_and_node_keeps_serving(ros, make, field):
    res = call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc', make()).result
    assert res.error_code == MlccResult.INVALID_REQUEST
    assert field in res.error_msg


def test_unreachable_and_unphysical_requests(ros):
    far = Pose()
    far.position.x = 100.0
    res = call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc', _task_request(ee_pose_des=[far])).result
    assert res.error_code == MlccResult.INVALID_REQUEST and 'task.ee_pose_des' in res.error_msg
    bad_q = Pose()
    bad_q.orientation.w = 0.0
    res = call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc',
               _task_request(ee_pose_des=[bad_q])).result
    assert res.error_code == MlccResult.INVALID_REQUEST and 'orientation' in res.error_msg
    req = _task_request()
    req.payload = [PayloadSpec(nominal_mass=-5.0)]
    res = call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc', req).result
    assert res.error_code == MlccResult.INVALID_REQUEST and 'payload.nominal_mass' in res.error_msg
    req.payload = [PayloadSpec(nominal_mass=1e4, coeff_y=[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 50.0])]
    res = call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc', req).result
    assert res.error_code == MlccResult.INVALID_REQUEST and 'payload' in res.error_msg
    # The node still serves a valid request afterwards.
    res = call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc', _task_request(named_configuration='B'))
    assert res.result.error_code == MlccResult.NONE and res.result.lambda_max > 0.0


def test_ik_answers_while_mlcc_computes_and_queued_calls_are_served(ros):
    """Event order, not timing: the IK answer arrives before the second queued MLCC finishes.

    The MLCC calls are made long (a 0.02 s control period: 4001 samples per run, seconds per
    search) so that the order holds on a loaded machine too.
    """
    cli = ros['client'].create_client(EvaluateMlcc, '/ffsm/evaluate_mlcc')
    assert cli.wait_for_service(timeout_sec=DISCOVERY_S)
    slow = [cli.call_async(_task_request(named_configuration=c,
                                         control_period=Duration(sec=0, nanosec=20_000_000)))
            for c in ('A', 'B')]
    time.sleep(0.02)
    ik = call(ros, SolveInitialConfiguration, '/ffsm/solve_initial_configuration',
              SolveInitialConfiguration.Request())
    assert ik.success
    assert not slow[1].done(), 'IK should return while the queued MLCC calls still run'
    deadline = time.monotonic() + 300
    while not all(f.done() for f in slow):
        assert time.monotonic() < deadline
        time.sleep(0.01)
    lams = [f.result().result.lambda_max for f in slow]
    assert all(f.result().result.error_code == 0 for f in slow) and lams[0] != lams[1]


def test_plan_motion_publishes_trajectory(ros):
    req = PlanMotion.Request()
    req.task.named_configuration = 'B'
    req.task.total_time = Duration(sec=8)
    req.task.accel_time = Duration(sec=2)
    req.task.decel_time = Duration(sec=2)
    req.payload_lambda = 0.2
    req.publish = True
    res = call(ros, PlanMotion, '/ffsm/plan_motion', req)
    assert res.error_code == 0, res.error_msg
    pts = res.motion.joint_trajectory.points
    assert len(pts) == 81 and len(res.motion.base_trajectory.points) == 81
    traj = wait_for(ros, JointTrajectory, '/ffsm/joint_trajectory', lambda m: len(m.points) == 81)
    assert np.allclose(traj.points[40].positions, pts[40].positions)
    for lam, why in ((-0.5, 'payload_lambda'), (11.0, 'max_lambda_upper')):   # bound: 10
        req.payload_lambda = lam
        res = call(ros, PlanMotion, '/ffsm/plan_motion', req)
        assert res.error_code == res.INVALID_REQUEST and why in res.error_msg, res.error_msg


def _optimize_goal(particles=4, generations=2, workers=1, **pso):
    from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
    from ffsm_msgs.msg import PsoSettings

    goal = OptimizeAction.Goal()
    goal.task.control_period = Duration(sec=1)      # 81 samples: a cheap task for tests
    goal.pso = [PsoSettings(particles=particles, generations=generations, workers=workers,
                            seed=3, **pso)]
    return goal


def _send_goal(ros, goal, feedback, cancel_after=None, timeout=120.0):
    from rclpy.action import ActionClient

    from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction

    client = ActionClient(ros['client'], OptimizeAction, '/ffsm/optimize_initial_configuration')
    assert client.wait_for_server(timeout_sec=DISCOVERY_S)
    fut = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    deadline = time.monotonic() + timeout
    while not fut.done():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    handle = fut.result()
    if not handle.accepted:
        return None, handle
    if cancel_after is not None:
        while len(feedback) < cancel_after:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        handle.cancel_goal_async()
    res_fut = handle.get_result_async()
    while not res_fut.done():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    return res_fut.result(), handle


def test_optimization_action_feedback_result_and_planner(ros):
    feedback = []
    wrapped, _ = _send_goal(ros, _optimize_goal(particles=4, generations=3), feedback)
    res = wrapped.result.result
    assert res.error_code == 0, res.error_msg
    assert [f.generation for f in feedback] == [1, 2, 3]
    assert all(f.generations_total == 3 for f in feedback)
    assert res.generations_done == 3 and res.evaluations == 12 and not res.canceled
    # The history is the best-so-far: monotone non-decreasing when maximizing.
    assert np.all(np.diff(res.best_value_history) >= 0.0)
    assert res.mlcc.lambda_max == pytest.approx(res.best_value_history[-1])
    sc = load_scenario(SCENARIO)
    reached = sc.system.ee_pose_fixed_base(np.array(res.q_ini)).translation
    assert np.allclose(reached, [-4.55, -6.7, 7.85], atol=1e-3)
    traj = wait_for(ros, JointTrajectory, '/ffsm/joint_trajectory',
                    lambda m: len(m.points) == 81
                    and np.allclose(m.points[0].positions, res.q_ini))
    assert traj.points


def test_optimization_cancel_returns_best_so_far(ros):
    from action_msgs.msg import GoalStatus

    feedback = []
    wrapped, _ = _send_goal(ros, _optimize_goal(particles=3, generations=40), feedback,
                            cancel_after=1)
    res = wrapped.result.result
    assert wrapped.status == GoalStatus.STATUS_CANCELED
    assert res.canceled and res.generations_done < 40 and len(res.q_r_best) == 7


def test_optimization_busy_and_blocking_service(ros):
    from ffsm_msgs.srv import OptimizeInitialConfiguration

    feedback = []
    from rclpy.action import ActionClient

    from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction

    client = ActionClient(ros['client'], OptimizeAction, '/ffsm/optimize_initial_configuration')
    assert client.wait_for_server(timeout_sec=DISCOVERY_S)
    running = client.send_goal_async(_optimize_goal(particles=3, generations=30),
                                     feedback_callback=lambda m: feedback.append(m))
    deadline = time.monotonic() + 60
    while not feedback:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    req = OptimizeInitialConfiguration.Request()
    req.task.control_period = Duration(sec=1)
    busy = call(ros, OptimizeInitialConfiguration, '/ffsm/optimize_initial_configuration', req)
    assert busy.result.error_code == busy.result.BUSY
    # MLCC calls are still served while the optimization runs.
    mlcc = call(ros, EvaluateMlcc, '/ffsm/evaluate_mlcc', _task_request(named_configuration='B'))
    assert mlcc.result.error_code == 0
    rejected = client.send_goal_async(_optimize_goal())
    while not rejected.done():
        time.sleep(0.01)
    assert not rejected.result().accepted
    running.result().cancel_goal_async()
    res_fut = running.result().get_result_async()
    while not res_fut.done():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    # Blocking service, two worker processes.
    req.pso = _optimize_goal(particles=2, generations=2, workers=2).pso
    res = call(ros, OptimizeInitialConfiguration, '/ffsm/optimize_initial_configuration', req,
               timeout=180.0).result
    assert res.error_code == 0, res.error_msg
    assert res.evaluations == 4 and len(res.best_value_history) == 2


@pytest.mark.parametrize('pso,field', [
    ({'q_r_min': [0.0] * 3, 'q_r_max': [1.0] * 3}, 'pso.q_r_min'),
    ({'q_r_min': [1.0] * 7, 'q_r_max': [0.0] * 7}, 'pso.q_r_min'),
    ({'c1': math.nan}, 'pso.c1'),
    ({'c1': -1.0}, 'c1'),
])
def test_bad_optimization_requests(ros, pso, field):
    from ffsm_msgs.srv import OptimizeInitialConfiguration

    req = OptimizeInitialConfiguration.Request()
    req.task.control_period = Duration(sec=1)
    req.pso = _optimize_goal(**pso).pso
    res = call(ros, OptimizeInitialConfiguration, '/ffsm/optimize_initial_configuration',
               req).result
    assert res.error_code == res.INVALID_REQUEST and field in res.error_msg


def test_unreachable_initial_pose_for_optimization(ros):
    from ffsm_msgs.srv import OptimizeInitialConfiguration

    req = OptimizeInitialConfiguration.Request()
    far = Pose()
    far.position.z = 60.0
    req.task.ee_pose_ini = [far]
    req.pso = _optimize_goal().pso
    res = call(ros, OptimizeInitialConfiguration, '/ffsm/optimize_initial_configuration',
               req).result
    assert res.error_code == res.INVALID_REQUEST and 'task.ee_pose_ini' in res.error_msg


def test_capacity_sweep_action(ros):
    from rclpy.action import ActionClient

    from ffsm_msgs.action import AnalyzeCapacity

    client = ActionClient(ros['client'], AnalyzeCapacity, '/ffsm/analyze_capacity')
    assert client.wait_for_server(timeout_sec=DISCOVERY_S)
    goal = AnalyzeCapacity.Goal(configurations=3, seed=2, lambda_grid_points=6,
                                output_dir='sweeps/first')
    goal.task.control_period = Duration(sec=1)
    feedback = []
    fut = client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback))
    deadline = time.monotonic() + 180
    while not fut.done():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    res_fut = fut.result().get_result_async()
    while not res_fut.done():
        assert time.monotonic() < deadline
        time.sleep(0.01)
    res = res_fut.result().result
    assert res.error_code == 0, res.error_msg
    assert res.configurations_done == 3 and feedback and feedback[-1].configurations_total == 3
    assert len(res.interval_lower) == len(res.interval_upper) >= 1
    for lam in [x for x in res.lambda_max if x > 0.0]:   # competent ones lie in the union
        assert any(lo - 1e-12 <= lam <= hi + 1e-12
                   for lo, hi in zip(res.interval_lower, res.interval_upper, strict=True))
    out = ros['output_root'] / 'sweeps' / 'first'
    assert res.output_dir == str(out.resolve())
    assert (out / 'sweep.json').stat().st_size > 100
    assert any(p.suffix == '.png' for p in out.iterdir())


def test_planner_playback_publishes_joint_states(ros):
    from sensor_msgs.msg import JointState

    ctx = ros['ctx']
    planner = PlannerNode(context=ctx, namespace='ffsm_playback', parameter_overrides=[
        Parameter('scenario', value=SCENARIO), Parameter('playback_rate', value=20.0)])
    executor = MultiThreadedExecutor(num_threads=2, context=ctx)
    executor.add_node(planner)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        states = []
        ros['client'].create_subscription(JointState, '/ffsm_playback/joint_states',
                                          states.append, 100)
        req = PlanMotion.Request(payload_lambda=0.1, publish=True)
        req.task.named_configuration = 'A'
        req.task.control_period = Duration(sec=1)
        res = call(ros, PlanMotion, '/ffsm_playback/plan_motion', req)
        assert res.error_code == 0
        deadline = time.monotonic() + 20
        while len(states) < 81 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert len(states) >= 81
        first = [s for s in states if np.allclose(s.position, res.motion.joint_trajectory.points[0]
                                                  .positions)]
        assert first and list(states[0].name) == [f'joint{i}' for i in range(1, 8)]
    finally:
        executor.shutdown()
        planner.destroy_node()
        thread.join(timeout=5)
