"""``/ffsm/optimize_trajectory`` through ROS (issue #21, item 4).

Evidence: the returned ``ee_trajectory`` fed back to ``/ffsm/evaluate_mlcc`` as
``TaskDefinition.ee_trajectory`` reproduces the reported lambda_max exactly; the straight line's
MlccResult equals ``evaluate_mlcc`` of the same task; bad goals are rejected naming the field.
"""

from builtin_interfaces.msg import Duration
import pytest
from ros_graph import Rejected, call, ros_graph, run_action, wait_for

from ffsm_msgs.action import OptimizeTrajectory
from ffsm_msgs.msg import MlccResult
from ffsm_msgs.srv import EvaluateMlcc, PlanMotion

SCENARIO = 'variant_base_inertia'
NAME = '/optimize_trajectory'


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('trajectory'), namespace='ffsm_traj',
                   max_workers=1, max_trajectory_evaluations=100) as g:
        yield g


def _goal(**fields):
    goal = OptimizeTrajectory.Goal()
    goal.task.named_configuration = 'B'
    goal.budget = 10                      # within this graph's max_trajectory_evaluations
    for k, v in fields.items():
        setattr(goal, k, v)
    return goal


def test_optimized_trajectory_is_usable_as_a_task_and_reproduces_its_lambda(ros):
    feedback = []
    goal = _goal(budget=12, seed=3, harmonics=1, duration_max=100.0)
    out = run_action(ros, OptimizeTrajectory, ros['ns'] + NAME, goal, timeout=600,
                     feedback=feedback).result
    assert out.error_code == 0, out.error_msg
    assert out.evaluations == 12 and not out.canceled
    assert feedback and feedback[-1].evaluations_total == 12
    assert 80.0 <= out.duration <= 100.0 and len(out.path_coefficients) == 4
    assert out.straight_mlcc.lambda_max == pytest.approx(0.57, abs=0.005)
    assert out.mlcc.lambda_max >= out.straight_mlcc.lambda_max
    assert out.gain == pytest.approx(out.mlcc.lambda_max / out.straight_mlcc.lambda_max)
    assert len(out.ee_trajectory.points) == 21
    assert not out.mlcc.motion.joint_trajectory.points          # include_motion false
    # Published with its motion on mlcc_result (the planner republishes it).
    pub = wait_for(ros, MlccResult, ros['ns'] + '/mlcc_result',
                   lambda m: m.lambda_max == out.mlcc.lambda_max
                   and len(m.motion.joint_trajectory.points) > 0)
    assert pub.motion.feasible
    # Fed back as is: the same lambda_max, bit for bit.
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'B'
    req.task.ee_trajectory = out.ee_trajectory
    again = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req, timeout=120).result
    assert again.error_code == 0, again.error_msg
    assert again.lambda_max == out.mlcc.lambda_max
    assert again.binding.kind_name == out.mlcc.binding.kind_name
    # The straight line's result is evaluate_mlcc of the plain task.
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'B'
    line = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req, timeout=120).result
    assert line.lambda_max == out.straight_mlcc.lambda_max
    # The planner plays the optimized motion.
    plan = PlanMotion.Request()
    plan.task.named_configuration = 'B'
    plan.task.ee_trajectory = out.ee_trajectory
    plan.payload_lambda = out.mlcc.lambda_max
    planned = call(ros, PlanMotion, ros['ns'] + '/plan_motion', plan, timeout=120)
    assert planned.error_code == 0, planned.error_msg
    assert planned.motion.feasible


@pytest.mark.parametrize('fields, words', [
    ({'budget': 101}, 'max_trajectory_evaluations'),
    ({'method': 'nelder'}, 'method: one of'),
    ({'duration_min': 90.0, 'duration_max': 85.0}, 'duration_max: 85 s is below'),
    ({'duration_min': -1.0}, 'duration_min: must be finite and >= 0'),
    ({'max_deviation': float('nan')}, 'max_deviation: must be finite'),
    ({'harmonics': 9}, 'harmonics: must be an integer in [1, 8]'),
    ({'knots': 2}, 'knots: must be an integer in [3,'),
    ({'duration_max': 1e7}, 'max_task_samples'),
    # issue #31: every candidate would be refused; rejected at goal time, not aborted
    ({'duration_min': 1e-300}, 'duration_min: 1e-300 s is shorter than 10 control periods'),
])
def test_bad_goals_are_rejected_naming_the_field(ros, fields, words):
    out = run_action(ros, OptimizeTrajectory, ros['ns'] + NAME, _goal(**fields), timeout=60)
    assert isinstance(out, Rejected), out
    assert words in out.reason, out.reason


def test_a_waypoint_task_is_rejected(ros):
    import numpy as np

    from ffsm_analysis.motion.trajectory import EeTrajectory
    from ffsm_analysis.nodes.trajectory_goal import trajectory_to_msg
    traj = EeTrajectory(np.array([0.0, 10.0]), np.zeros((2, 3)), np.array([np.eye(3)] * 2))
    goal = _goal()
    goal.task.ee_trajectory = trajectory_to_msg(traj)
    goal.task.control_period = Duration(sec=1)
    out = run_action(ros, OptimizeTrajectory, ros['ns'] + NAME, goal, timeout=60)
    assert isinstance(out, Rejected) and 'task.ee_trajectory: must be empty' in out.reason


def test_cancel_returns_the_best_so_far(ros):
    out = run_action(ros, OptimizeTrajectory, ros['ns'] + NAME, _goal(budget=100),
                     timeout=600, cancel_after_accept=True).result
    assert out.canceled and out.error_code == OptimizeTrajectory.Result.CANCELED
    assert out.evaluations < 100
    assert out.mlcc.lambda_max == pytest.approx(0.57, abs=0.005)    # the straight line
