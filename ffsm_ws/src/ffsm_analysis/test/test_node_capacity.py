"""Capacity breakdown through the ROS interfaces (issue #20, items 4-6).

The numbers are checked against the core (``capacity.evaluate_capacity``), whose own tests check
them against one ordinary search per family (``test_capacity.py``).
"""

from builtin_interfaces.msg import Duration
import pytest
from ros_graph import call, ros_graph, run_action

from ffsm_analysis.capacity.breakdown import evaluate_capacity
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import BindingConstraint, MlccResult, PsoSettings
from ffsm_msgs.msg import ConstraintLimits as LimitsMsg
from ffsm_msgs.msg import SearchSettings as SearchMsg
from ffsm_msgs.srv import CheckPayloadFeasibility, EvaluateMlcc

SCENARIO = 'variant_base_inertia'
INVALID = MlccResult.INVALID_REQUEST


@pytest.fixture(scope='module')
def sc():
    return load_scenario(SCENARIO)


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('capacity'), namespace='ffsm_cap',
                   max_lambda_upper=4.0) as g:
        yield g


def _mlcc(ros, **task):
    req = EvaluateMlcc.Request()
    for k, v in task.items():
        setattr(req.task, k, v)
    return req


def test_variant_b_reports_attitude_and_the_breakdown(ros, sc):
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc',
               _mlcc(ros, named_configuration='B')).result
    assert res.error_code == 0, res.error_msg
    core = evaluate_capacity(TrajectoryTracker(sc.system, sc.task(sc.configuration('B')),
                                               sc.limits), sc.payload, sc.search)
    assert res.binding.kind == BindingConstraint.KIND_BASE_ATTITUDE
    assert res.lambda_max == core.lambda_max and res.lambda_upper == 1.0
    got = {c.kind_name: c for c in res.family_limits}
    assert [c.kind_name for c in res.family_limits] == [c.name for c in core.family_limits]
    for c in core.family_limits:
        assert got[c.name].lambda_limit == pytest.approx(c.lambda_limit, abs=1e-12)
        assert got[c.name].binds == c.binds
    assert got['joint_torque'].name == 'joint3' and got['base_attitude'].binds
    assert not got['joint_angle'].binds and got['joint_angle'].index == -1
    assert 0.5 < res.min_singular_value < 2.0 and not res.near_singular
    assert 'bound by base_attitude' in res.summary and 'next: joint_torque' in res.summary


def test_lambda_upper_above_one_and_nothing_binding(ros, sc):
    inf = 1e9
    req = _mlcc(ros, named_configuration='B')
    req.limits = [LimitsMsg(qdot_max=[inf] * 7, tau_min=[-inf] * 7, tau_max=[inf] * 7,
                            base_attitude_max=[3.0] * 3)]
    req.search = [SearchMsg(initial_step=0.25, lambda_upper=2.0)]
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
    assert res.error_code == 0, res.error_msg
    assert res.lambda_max == 2.0 and res.lambda_upper == 2.0
    assert res.payload_mass == pytest.approx(2.0 * sc.payload.mass)
    assert res.binding.kind == BindingConstraint.KIND_NONE and res.binding.name == ''
    assert 'no constraint binds up to lambda_upper 2' in res.summary
    assert all(not c.binds for c in res.family_limits)
    # Beyond the operator's bound (node parameter max_lambda_upper = 4): refused, named.
    req.search = [SearchMsg(initial_step=0.25, lambda_upper=5.0)]
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
    assert res.error_code == INVALID and 'max_lambda_upper' in res.error_msg
    feas = CheckPayloadFeasibility.Request(task=req.task, limits=req.limits, payload_lambda=3.0)
    out = call(ros, CheckPayloadFeasibility, ros['ns'] + '/check_payload_feasibility',
               feas).result
    assert out.error_code == 0 and out.feasible and out.payload_lambda == 3.0
    feas.payload_mass = 5.0 * sc.payload.mass
    out = call(ros, CheckPayloadFeasibility, ros['ns'] + '/check_payload_feasibility',
               feas).result
    assert out.error_code == INVALID and 'max_lambda_upper' in out.error_msg


def test_optimization_result_carries_the_breakdown(ros):
    goal = OptimizeAction.Goal()
    goal.task.control_period = Duration(sec=1)
    goal.pso = [PsoSettings(particles=3, generations=1, workers=1, seed=5)]
    res = run_action(ros, OptimizeAction, ros['ns'] + '/optimize_initial_configuration',
                     goal, timeout=240).result.result
    assert res.error_code == 0, res.error_msg
    assert len(res.mlcc.family_limits) == 5 and res.mlcc.summary
    limits = [c.lambda_limit for c in res.mlcc.family_limits if c.binds]
    assert res.mlcc.lambda_max <= min(limits) + 1e-12


def test_capacity_vs_duration_service(ros, sc):
    """Payload vs duration through ROS equals the core (duration.py), and the minimum duration
    for a coefficient between the rate-bound 70 s and the attitude-bound 80 s."""
    from ffsm_analysis.capacity.duration import capacity_vs_duration, minimum_duration
    from ffsm_msgs.srv import CapacityVsDuration

    req = CapacityVsDuration.Request(durations=[70.0, 80.0, 160.0], payload_lambda=0.572,
                                     min_duration=30.0, max_duration=120.0)
    req.task.named_configuration = 'B'
    res = call(ros, CapacityVsDuration, ros['ns'] + '/capacity_vs_duration', req)
    assert res.error_code == 0, res.error_msg
    task = sc.task(sc.configuration('B'))
    core = capacity_vs_duration(sc.system, task, sc.limits, sc.payload, [70.0, 80.0, 160.0],
                                sc.search)
    assert [c.duration for c in res.capacities] == [70.0, 80.0, 160.0]
    assert [c.result.lambda_max for c in res.capacities] == [p.result.lambda_max for p in core]
    assert [c.result.binding.kind_name for c in res.capacities] == [
        'joint_rate', 'base_attitude', 'base_attitude']
    shortest = minimum_duration(sc.system, task, sc.limits, sc.payload, 0.572, 30.0, 120.0)
    assert res.minimum_duration == shortest.duration and 70.0 < res.minimum_duration <= 80.0
    # Above the attitude ceiling: no duration carries it, and the answer says why.
    req.payload_lambda, req.durations = 0.58, [80.0]
    res = call(ros, CapacityVsDuration, ros['ns'] + '/capacity_vs_duration', req)
    assert res.error_code == 0 and res.minimum_duration == 0.0
    assert res.minimum_duration_binding.kind_name == 'base_attitude'
    for bad, field in (([], 'durations'), ([-1.0], 'durations[0]'), ([1e9], 'max_task_samples'),
                       ([80.0] * 21, 'max_durations')):
        req.durations = bad
        out = call(ros, CapacityVsDuration, ros['ns'] + '/capacity_vs_duration', req)
        assert out.error_code == INVALID and field in out.error_msg, out.error_msg


def test_time_optimal_timing_service(ros, sc):
    """TOPP-RA through ROS equals the core (time_optimal.py); the returned trajectory, fed back
    as TaskDefinition.ee_trajectory, passes check_payload_feasibility at the same lambda."""
    from ffsm_analysis.capacity.time_optimal import TimeOptimalSettings, time_optimal_timing
    from ffsm_msgs.srv import TimeOptimalTiming

    req = TimeOptimalTiming.Request(payload_lambda=0.2, grid_points=200,
                                    uniform_min_duration=30.0, uniform_max_duration=120.0)
    req.task.named_configuration = 'A'
    res = call(ros, TimeOptimalTiming, ros['ns'] + '/time_optimal_timing', req, timeout=120)
    assert res.error_code == 0, res.error_msg
    core = time_optimal_timing(sc.system, sc.task(sc.configuration('A')), sc.limits, sc.payload,
                               0.2, TimeOptimalSettings(grid_points=200))
    assert res.feasible and res.check.feasible and res.reason == ''
    assert res.duration == pytest.approx(core.duration, abs=1e-9)
    assert len(res.ee_trajectory.points) == 200 and res.safety == 0.98
    assert 0.0 < res.duration < res.uniform_duration          # measured 51.2 s vs 76.7 s
    feas = CheckPayloadFeasibility.Request(payload_lambda=0.2)
    feas.task.named_configuration = 'A'
    feas.task.ee_trajectory = res.ee_trajectory
    out = call(ros, CheckPayloadFeasibility, ros['ns'] + '/check_payload_feasibility',
               feas).result
    assert out.error_code == 0 and out.feasible, out.error_msg
    # Above the attitude ceiling of B no timing exists, and the answer says which family.
    req.payload_lambda, req.uniform_max_duration, req.uniform_min_duration = 0.6, 0.0, 0.0
    req.task.named_configuration = 'B'
    res = call(ros, TimeOptimalTiming, ros['ns'] + '/time_optimal_timing', req, timeout=120)
    assert res.error_code == 0 and not res.feasible and not res.ee_trajectory.points
    assert res.check.first_violation.kind_name == 'base_attitude' and res.duration == 0.0
    for field, value, needle in (('payload_lambda', -1.0, 'payload_lambda'),
                                 ('payload_lambda', float('nan'), 'payload_lambda'),
                                 ('grid_points', 5, 'grid_points'),
                                 ('grid_points', 5000, 'max_time_optimal_grid_points'),
                                 ('safety', 2.0, 'safety'),
                                 ('uniform_max_duration', -3.0, 'uniform_min_duration')):
        bad = TimeOptimalTiming.Request(payload_lambda=0.2, grid_points=50)
        setattr(bad, field, value)
        out = call(ros, TimeOptimalTiming, ros['ns'] + '/time_optimal_timing', bad)
        assert out.error_code == INVALID and needle in out.error_msg, out.error_msg
    empty = TimeOptimalTiming.Request(payload_lambda=0.2)
    empty.task.control_period = Duration(sec=1)
    empty.task.tracking_mode = empty.task.MODE_POSITION_FIXED_BASE_ATTITUDE
    out = call(ros, TimeOptimalTiming, ros['ns'] + '/time_optimal_timing', empty)
    assert out.error_code == INVALID and 'task.mode' in out.error_msg, out.error_msg
    out = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc',
               _mlcc(ros, named_configuration='B'))
    assert out.result.error_code == 0            # the node keeps serving
