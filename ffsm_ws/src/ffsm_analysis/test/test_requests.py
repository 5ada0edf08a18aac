"""The node request layer (nodes/requests.py): msg -> Problem, as the CLI/YAML builds it.

No ROS graph: the request messages are built and converted in-process.  The evidence that the
node and the CLI mean the same problem is that both resolve to the same TrackingTask, IK target,
payload, limits and search settings, and that one seed evaluates to the same MLCC.
"""

import dataclasses
import math

from builtin_interfaces.msg import Duration
import numpy as np
import pytest

from ffsm_analysis.capacity.mlcc import check_feasibility
from ffsm_analysis.capacity.time_optimal import time_optimal_timing
from ffsm_analysis.model.poses import pose_from_vector
from ffsm_analysis.motion.trajectory import TaskError
from ffsm_analysis.nodes import requests as rq
from ffsm_analysis.nodes.conversions import RequestError, se3_to_pose
from ffsm_analysis.optimization.initial_configuration import evaluate_seed
from ffsm_analysis.scenario.parallel import cached_scenario
from ffsm_analysis.scenario.problem import Problem, TaskSpec
from ffsm_msgs.action import AnalyzeCapacity
from ffsm_msgs.srv import CheckPayloadFeasibility, SolveInitialConfiguration

SCEN = 'variant_base_inertia'
Q_SEED = np.radians([-43.6, -30.5, -8.8, -80.6, 95.1, -155.9, 53.0])


@pytest.fixture(scope='module')
def sc():
    return cached_scenario(SCEN)


def _goal(dt: float) -> AnalyzeCapacity.Goal:
    g = AnalyzeCapacity.Goal()
    g.task.control_period = Duration(sec=int(dt), nanosec=int(round(dt % 1 * 1e9)))
    return g


def _same_task(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if hasattr(x, 'homogeneous'):
            np.testing.assert_array_equal(x.homogeneous, y.homogeneous, err_msg=f.name)
        elif isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


def test_node_request_builds_the_problem_the_cli_builds(sc):
    node = rq.job_problem(_goal(0.5), SCEN, sc)
    cli = Problem(SCEN, TaskSpec(dt=0.5))                   # ffsm_study --dt 0.5
    assert node.source == cli.source == SCEN
    _same_task(node.task_of(Q_SEED), cli.task_of(Q_SEED))
    np.testing.assert_array_equal(node.target().homogeneous, cli.target().homogeneous)
    for a, b in zip(node.resolved(), cli.resolved(), strict=True):
        assert a is b                                       # the scenario's own objects
    assert node.ik_settings() == cli.ik_settings() == sc.ik
    assert evaluate_seed(node, False, Q_SEED) == evaluate_seed(cli, False, Q_SEED)


def test_request_ik_target_and_atlas_straight_line(sc):
    g = _goal(0.5)
    x_ini = pose_from_vector([-4.55, -6.7, 7.85, 1.5, 0.0, -3.0])
    g.task.ee_pose_ini = [se3_to_pose(x_ini)]
    p = rq.job_problem(g, SCEN, sc)
    assert np.allclose(p.ik_target.homogeneous, x_ini.homogeneous, atol=1e-12)
    assert p.task.straight_line           # the node resolved the path: no default trajectory
    atlas = p.with_task(ee_pose_des=None, ee_trajectory=None)
    assert atlas.task.ee_pose_des is None and atlas.trajectory() is None
    assert p.task.ee_pose_des is not None                                 # p is unchanged


def test_request_errors_name_the_field(sc):
    g = _goal(0.5)
    g.task.q_ini = list(Q_SEED)
    with pytest.raises(RequestError, match='task.q_ini'):
        rq.job_problem(g, SCEN, sc)
    g = _goal(0.5)
    g.task.redundancy_gain = 2.0
    with pytest.raises(RequestError, match='task.redundancy_gain'):
        rq.job_problem(g, SCEN, sc)


def test_ik_request_defaults_are_the_scenario_ik_section(sc):
    target, seed, base, ik = rq.ik_request(SolveInitialConfiguration.Request(), sc)
    assert ik == sc.ik and ik.tolerance == 1e-3 and ik.max_iterations == 100
    np.testing.assert_array_equal(seed, sc.configuration('A'))
    r = SolveInitialConfiguration.Request(tolerance=1e-5, max_iterations=7)
    assert rq.ik_request(r, sc)[3] == dataclasses.replace(sc.ik, tolerance=1e-5,
                                                          max_iterations=7)
    with pytest.raises(RequestError, match='tolerance'):
        rq.ik_request(SolveInitialConfiguration.Request(tolerance=-1.0), sc)


@pytest.mark.parametrize('lam', [-0.1, math.nan, math.inf])
def test_lambda_is_checked_by_one_rule_in_every_layer(sc, lam):
    """Node request, feasibility and time-optimal timing refuse the same lambdas, same words."""
    words = 'payload coefficient must be finite and >= 0'
    req = CheckPayloadFeasibility.Request(payload_lambda=lam)
    with pytest.raises(RequestError, match=f'payload_lambda: {words}'):
        rq.feasibility_lambda(req, sc.payload)
    tracker = Problem(SCEN, TaskSpec(dt=1.0)).tracker(sc.configuration('A'))
    with pytest.raises(ValueError, match=f'lambda: {words}'):
        check_feasibility(tracker, sc.payload, lam)
    with pytest.raises(TaskError, match=f'payload_lambda: {words}'):
        time_optimal_timing(sc.system, tracker.task, sc.limits, sc.payload, lam)


def test_feasibility_lambda_from_a_mass(sc):
    req = CheckPayloadFeasibility.Request(payload_mass=0.25 * sc.payload.mass)
    assert rq.feasibility_lambda(req, sc.payload) == pytest.approx(0.25, rel=1e-15)
    with pytest.raises(RequestError, match='payload_mass'):
        rq.feasibility_lambda(CheckPayloadFeasibility.Request(payload_mass=-1.0), sc.payload)


def test_a_node_problem_round_trips_through_pickle_and_stays_small(sc):
    """Workers receive the Problem pickled; they rebuild the system from its source."""
    import pickle

    p = rq.job_problem(_goal(1.0), SCEN, sc)
    blob = pickle.dumps(p)
    back = pickle.loads(blob)
    assert back.source == p.source and back.overrides().keys() == p.overrides().keys()
    _same_task(back.task_of(Q_SEED), p.task_of(Q_SEED))
    assert evaluate_seed(back, False, Q_SEED) == evaluate_seed(p, False, Q_SEED)
    # No model inside: a few kB (the scenario's system, rebuilt per worker, is far larger).
    assert len(blob) < 16_000 < len(pickle.dumps(sc.system.model))


def test_atlas_goal_becomes_a_straight_line_spec(sc):
    from ffsm_msgs.action import ComputeAtlas

    g = ComputeAtlas.Goal(box_lower=[-1.0, -0.5, 0.0], box_upper=[1.0, 0.5, 0.0],
                          box_points=[2, 2, 1], configurations=['A', 'B'], output_name='a')
    g.task.control_period = Duration(sec=0, nanosec=500_000_000)
    spec = rq.atlas_spec(g, SCEN, sc)
    assert spec.configurations == ('A', 'B') and spec.grid.size == 4
    assert spec.problem.task.ee_pose_des is None and spec.problem.trajectory() is None
    assert spec.validated().fingerprint() == spec.fingerprint()      # already normalized
    g.task.ee_pose_des = [se3_to_pose(sc.ee_pose_des)]
    with pytest.raises(RequestError, match='task.ee_pose_des'):
        rq.atlas_spec(g, SCEN, sc)


def _knots(sc, velocity):
    """A two-knot waypoint trajectory from the start pose of A, with one knot velocity."""
    from geometry_msgs.msg import Transform, Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    start = sc.system.ee_pose(sc.system.configuration(sc.configuration('A')))
    msg = MultiDOFJointTrajectory(joint_names=['ee'])
    for t, dx in ((0, 0.0), (80, 0.5)):
        pose = se3_to_pose(start)
        tf = Transform()
        tf.translation.x = pose.position.x + dx
        tf.translation.y, tf.translation.z = pose.position.y, pose.position.z
        tf.rotation = pose.orientation
        tw = Twist()
        tw.linear.x = velocity if t == 80 else 0.0
        msg.points.append(MultiDOFJointTrajectoryPoint(
            transforms=[tf], velocities=[tw], time_from_start=Duration(sec=t)))
    return msg


def test_implausible_knot_velocities_and_momentum_are_refused(sc):
    """Issue #31: a knot velocity of 1e300 (an internal error before) and a momentum that would
    spin the whole system at 1e6 rad/s are refused naming the field; plausible ones pass."""
    req = CheckPayloadFeasibility.Request()
    req.task.named_configuration = 'A'
    req.task.ee_trajectory = _knots(sc, 1e300)
    with pytest.raises(RequestError, match=r'ee_trajectory: point 1 velocity: .*plausible'):
        rq.service_task(req, sc)
    req.task.ee_trajectory = _knots(sc, 0.001)
    task, _, _ = rq.service_task(req, sc)
    assert task.ee_trajectory is not None
    req = CheckPayloadFeasibility.Request()
    req.task.named_configuration = 'A'
    mass = sum(sc.system.model.inertias[j].mass for j in range(1, sc.system.model.njoints))
    req.task.initial_momentum = [0.0, 0.0, 0.0, 0.0, 0.0, mass * 1e6]
    with pytest.raises(RequestError, match='task.initial_momentum: .*plausible'):
        rq.service_task(req, sc)
    req.task.initial_momentum = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    task, _, _ = rq.service_task(req, sc)
    assert task.momentum is not None
