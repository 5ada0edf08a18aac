"""Trust boundary of the planner and the analysis node on a live graph (issue #31, R1 and R5).

Each case is a reported attack that succeeded before the fix: a forged or replayed result
republished after its publisher left the graph, a physically impossible motion from the
analysis node's own identity, ``plan_motion {publish: true}`` of an infeasible motion, an
impostor named ``/<ns>/analysis`` that nobody noticed, and ``use_sim_time`` set by a peer.
"""

import dataclasses
import threading
import time

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_graph import call, ros_graph

from ffsm_analysis.nodes.analysis_node import LATCHED
from ffsm_analysis.nodes.conversions import RequestError
from ffsm_msgs.msg import MlccResult
from ffsm_msgs.srv import EvaluateMlcc, PlanMotion

SCENARIO = 'variant_base_inertia'
NS = 'ffsm_trust'


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('trust'), namespace=NS) as g:
        yield g


def _wait(predicate, timeout=30.0):
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.02)
    return predicate()


@pytest.fixture(scope='module')
def genuine(ros):
    """A result of the analysis node, republished, with the origin the planner received."""
    planner = ros['planner']
    seen = []
    check = planner._check_result

    def recording(*args):         # (msg, origin); the code before the fix passed msg only
        seen.append(args + (None,))
        return check(*args)

    planner._check_result = recording
    try:
        published = planner.published
        req = EvaluateMlcc.Request(include_motion=True)
        req.task.named_configuration = 'B'
        req.task.control_period = Duration(sec=1)
        res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
        assert res.error_code == 0 and res.motion.complete and res.motion.feasible, res.error_msg
        assert _wait(lambda: planner.published > published), planner.last_rejection
    finally:
        planner._check_result = check
    return seen[-1][:2]


def test_the_planner_knows_who_sent_a_result(ros, genuine):
    msg, origin = genuine
    gids = [bytes(i.endpoint_gid) for i in ros['planner'].get_publishers_info_by_topic(
        ros['ns'] + '/mlcc_result') if i.node_name == 'analysis']
    assert origin is not None and gids == [origin.gid]       # the reception's GID


def _forged(msg, kind):
    """A copy of ``msg``: byte for byte (a replay) or a different, made-up lambda."""
    out = MlccResult()
    for name in out.get_fields_and_field_types():
        setattr(out, name, getattr(msg, name))
    if kind == 'lambda':
        out.lambda_max = msg.lambda_max * 0.5
        out.summary = 'forged'
    return out


@pytest.mark.parametrize('kind', ['replay', 'lambda'])
def test_a_publisher_that_left_before_the_callback_is_rejected_by_its_gid(ros, genuine, kind):
    """R1: publish, leave the graph while the planner is busy, then the planner looks."""
    import rclpy

    planner = ros['planner']
    msg = _forged(genuine[0], kind)
    check, taken, go = planner._check_result, threading.Event(), threading.Event()

    def busy(*args):              # the planner is busy (a slow plan_motion) when it takes it
        taken.set()
        go.wait(30.0)
        return check(*args)

    planner._check_result = busy
    forger = rclpy.create_node('forger', namespace=NS, context=ros['ctx'])
    topic = ros['ns'] + '/mlcc_result'
    try:
        published, rejected = planner.published, planner.rejected_results
        pub = forger.create_publisher(MlccResult, topic, LATCHED)
        assert _wait(lambda: planner.count_publishers(topic) == 2)
        pub.publish(msg)
        assert taken.wait(30.0), 'the planner never took the forged message'
        forger.destroy_publisher(pub)
        assert _wait(lambda: planner.count_publishers(topic) == 1)   # only the analysis node
        go.set()
        assert _wait(lambda: planner.rejected_results > rejected or planner.published > published)
        assert planner.published == published and planner.rejected_results == rejected + 1
        assert 'not by /ffsm_trust/analysis' in planner.last_rejection, planner.last_rejection
        assert 'no longer on the graph' in planner.last_rejection
    finally:
        go.set()
        planner._check_result = check
        forger.destroy_node()


def _with(origin, **changes):
    return dataclasses.replace(origin, **changes)


def test_a_replay_or_stale_result_of_the_analysis_node_is_not_republished(ros, genuine):
    planner = ros['planner']
    msg, origin = genuine
    with pytest.raises(RequestError, match='replay'):
        planner._check_result(msg, origin)                 # the same bytes again
    with pytest.raises(RequestError, match='stale'):
        planner._check_result(msg, _with(origin, digest='other', sequence=origin.sequence - 1))
    planner._check_result(msg, _with(origin, digest='new', sequence=origin.sequence + 1))


@pytest.mark.parametrize('forgery,reason', [
    ('zero_velocities', 'not those of the positions'),
    ('late_samples', 'Eq. 11'),
    ('out_of_limits', 'outside its limits'),
    ('infeasible', 'publish_infeasible'),
])
def test_a_motion_the_model_cannot_perform_is_refused_even_from_the_analysis_node(
        ros, genuine, forgery, reason):
    planner = ros['planner']
    msg, origin = genuine
    bad = _forged(msg, 'replay')
    pts = bad.motion.joint_trajectory.points
    if forgery == 'zero_velocities':
        for p in pts:
            p.velocities = [0.0] * len(p.velocities)
        for p in bad.motion.base_trajectory.points:
            p.velocities[0].linear.x = p.velocities[0].linear.y = p.velocities[0].linear.z = 0.0
            p.velocities[0].angular.x = p.velocities[0].angular.y = 0.0
            p.velocities[0].angular.z = 0.0
    elif forgery == 'late_samples':
        for p in pts[len(pts) // 2:]:
            p.positions = [v + 0.05 for v in p.positions]
    elif forgery == 'out_of_limits':
        pts[len(pts) // 2].positions[1] = 100.0
    else:
        bad.motion.feasible = False
    fresh = _with(origin, digest=forgery, sequence=origin.sequence + 1)
    with pytest.raises(RequestError, match=reason):
        planner._check_result(bad, fresh)


def test_publish_true_of_an_infeasible_motion_is_refused_by_default(ros):
    planner = ros['planner']
    published = planner.published
    req = PlanMotion.Request(payload_lambda=0.3, publish=True)
    req.task.named_configuration = 'A'                     # infeasible at 0.3 (joint rate)
    res = call(ros, PlanMotion, ros['ns'] + '/plan_motion', req)
    assert res.error_code == PlanMotion.Response.INVALID_REQUEST, res.error_msg
    assert 'publish_infeasible' in res.error_msg and not res.motion.feasible
    assert res.motion.complete and len(res.motion.joint_trajectory.points) > 1
    time.sleep(0.5)
    assert planner.published == published
    req.payload_lambda = 0.0                               # feasible: published
    res = call(ros, PlanMotion, ros['ns'] + '/plan_motion', req)
    assert res.error_code == 0 and res.motion.feasible, res.error_msg
    assert planner.published == published + 1
    for name, value in (('publish_infeasible', True), ('use_sim_time', True)):
        out = planner.set_parameters([Parameter(name, value=value)])[0]
        assert not out.successful and 'read-only' in out.reason, (name, out.reason)
    assert not planner.publish_infeasible and not planner.get_parameter('use_sim_time').value


def test_an_impostor_named_analysis_is_logged_and_on_diagnostics(ros):
    """R5: a plain node named /<ns>/analysis serving evaluate_mlcc with a made-up lambda."""
    import rclpy

    client = ros['client']
    name = f'/{NS}/analysis'
    statuses, logs = [], []
    diag = client.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: statuses.extend(s for s in m.status if s.hardware_id == name),
        QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    rosout = client.create_subscription(
        Log, '/rosout', lambda m: logs.append(m) if m.name == f'{NS}.analysis' else None,
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    assert _wait(lambda: statuses), 'no /diagnostics from the analysis node'
    assert statuses[-1].level == DiagnosticStatus.OK, statuses[-1].message
    impostor = rclpy.create_node('analysis', namespace=NS, context=ros['ctx'])

    def made_up(request, response):
        response.result.lambda_max = 0.99
        return response

    impostor.create_service(EvaluateMlcc, 'evaluate_mlcc', made_up)
    try:
        assert _wait(lambda: any(s.level == DiagnosticStatus.ERROR for s in statuses))
        error = next(s for s in statuses if s.level == DiagnosticStatus.ERROR)
        assert f'2 nodes named {name}' in error.message, error.message
        assert f'2 servers of /{NS}/evaluate_mlcc' in error.message, error.message
        assert {v.key for v in error.values} == {'duplicate_node', 'duplicate_server'}
        assert _wait(lambda: any(m.level == Log.ERROR and 'impostor' in m.msg for m in logs))
    finally:
        impostor.destroy_node()
    count = len(statuses)
    assert _wait(lambda: len(statuses) > count and statuses[-1].level == DiagnosticStatus.OK)
    client.destroy_subscription(diag)
    client.destroy_subscription(rosout)
