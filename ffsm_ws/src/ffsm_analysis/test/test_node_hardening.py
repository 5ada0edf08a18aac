"""Hardening, round two (issue #25): effort budgets, deadlines, prompt cancel, capped echoes.

Each test reproduces a reported finding against a live analysis node; each failed before its
fix (N3: the request ran for hours; N6: the 1 MB input came back in full).
"""

import gc
import os
from pathlib import Path
import time

from builtin_interfaces.msg import Duration
import pytest
from ros_graph import DISCOVERY_S, Rejected, call, ros_graph, run_action, wait_future

from ffsm_analysis.nodes import MAX_MESSAGE, error_message, pricing
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import InitialConfigurationResult, MlccResult, PsoSettings
from ffsm_msgs.msg import SearchSettings as SearchMsg
from ffsm_msgs.srv import CheckPayloadFeasibility, EvaluateMlcc

SCENARIO = 'variant_base_inertia'
INVALID, CANCELED = MlccResult.INVALID_REQUEST, MlccResult.CANCELED


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('hardening'), namespace='ffsm_hard',
                   max_service_seconds=60.0) as g:
        yield g


def _heavy(**task):
    """The N3 request: every field inside its own bound, their product hours of work."""
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'A'
    req.task.control_period = Duration(sec=0, nanosec=5_000_000)         # 16 001 samples
    req.task.redundancy_resolution = 'kinetic_energy'                   # the Python loop
    for k, v in task.items():
        setattr(req.task, k, v)
    req.search = [SearchMsg(initial_step=0.001)]                        # ~2 200 runs
    return req


def test_effort_product_is_refused_up_front(ros):
    t0 = time.monotonic()
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', _heavy()).result
    assert res.error_code == INVALID, res.error_msg
    assert 'max_service_seconds' in res.error_msg and 'nullspace' in res.error_msg
    assert time.monotonic() - t0 < 30.0           # refused, not computed (it would take hours)
    # The node still serves, and a modest request on the same path is accepted.
    ok = _heavy(control_period=Duration(sec=1))
    ok.search = [SearchMsg(initial_step=0.05, max_refinements=2)]
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', ok).result
    assert res.error_code == 0, res.error_msg


def test_deadline_cancels_work_that_was_predicted_short(ros, monkeypatch):
    """A prediction that is wrong (here: per-sample costs patched to ~0) cannot hold the node:
    the wall-clock deadline (max_service_seconds, 60 s here; 2 s by patching the node) stops it."""
    monkeypatch.setattr(ros['analysis'], 'pricing', pricing.fixed({'kernel': 1e-12}))
    monkeypatch.setattr(ros['analysis'].bounds, 'max_service_seconds', 2.0)
    t0 = time.monotonic()
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', _heavy()).result
    elapsed = time.monotonic() - t0
    assert res.error_code == CANCELED and 'deadline' in res.error_msg, res.error_msg
    assert 'max_service_seconds' in res.error_msg
    assert elapsed < 30.0                # 2 s plus at most one block of 32 Python samples
    feas = CheckPayloadFeasibility.Request(task=_heavy().task, payload_lambda=0.1)
    res = call(ros, CheckPayloadFeasibility, ros['ns'] + '/check_payload_feasibility',
               feas).result
    assert res.error_code in (0, CANCELED), res.error_msg


def test_canceled_optimization_terminates_its_workers(ros, monkeypatch):
    """Cancel while two workers are each inside a minutes-long particle: answered at once.

    Before the fix the pool was shut down *waiting* for the running particles (> 60 s).
    """
    from rclpy.action import ActionClient

    # priced on this machine (issue #31) this goal is hours of CPU: allowed here
    monkeypatch.setattr(ros['analysis'].bounds, 'max_job_seconds', 1e6)

    goal = OptimizeAction.Goal()
    goal.task.control_period = Duration(sec=0, nanosec=10_000_000)       # 8 001 samples
    goal.task.redundancy_resolution = 'kinetic_energy'
    goal.search = [SearchMsg(initial_step=0.005)]
    goal.pso = [PsoSettings(particles=2, generations=1, workers=2, seed=3)]
    # Not destroyed while the graph spins (a race in rclpy, see ros_graph._client): it goes
    # with the client node.
    client = ActionClient(ros['client'], OptimizeAction,
                          ros['ns'] + '/optimize_initial_configuration')
    assert client.wait_for_server(timeout_sec=DISCOVERY_S)
    handle = wait_future(client.send_goal_async(goal), 60, 'goal')
    assert handle.accepted
    time.sleep(8.0)               # the workers are up and inside their particles
    t0 = time.monotonic()
    handle.cancel_goal_async()
    res = wait_future(handle.get_result_async(), 120, 'result').result.result
    latency = time.monotonic() - t0
    assert res.error_code == InitialConfigurationResult.CANCELED and res.canceled
    assert res.generations_done == 0
    # Each particle alone is ~200 runs of 8 001 Python samples (minutes); the answer comes
    # within one poll and the termination of the two workers (bound: a loaded machine).
    assert latency < 20.0, latency


def test_echoed_input_is_capped(ros):
    """N6: a 1 MB scheme name comes back as <= MAX_MESSAGE characters, naming the field."""
    req = EvaluateMlcc.Request()
    req.task.redundancy_resolution = 'x' * 1_000_000
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
    assert res.error_code == INVALID
    assert len(res.error_msg) <= MAX_MESSAGE and 'task.redundancy_resolution' in res.error_msg
    assert 'characters cut' in res.error_msg
    assert error_message('short') == 'short'


def _rss_mb() -> float:
    with open('/proc/self/statm') as f:
        return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE') / 2**20


def test_refused_goals_do_not_pin_memory(ros):
    """N1: 30 goals of 4 MB, each refused, are rejected in the goal callback, never stored.

    Before the fix each was accepted, then aborted, and rclpy kept its request and result for
    result_timeout (900 s): 40 goals of 16 MB held 787 MB.
    """
    gc.collect()
    before = _rss_mb()
    held = len(ros['analysis'].optimize_server._goal_handles)   # earlier tests' goals
    n = 500_000                                               # 4 MB of float64 per goal
    for _ in range(30):
        goal = OptimizeAction.Goal()
        goal.pso = [PsoSettings(particles=2, generations=1, q_r_min=[0.0] * n,
                                q_r_max=[1.0] * n)]
        res = run_action(ros, OptimizeAction, ros['ns'] + '/optimize_initial_configuration',
                         goal)
        assert isinstance(res, Rejected) and 'pso.q_r_min' in res.reason, res
        del goal
    gc.collect()
    assert len(ros['analysis'].optimize_server._goal_handles) == held   # nothing retained
    assert _rss_mb() - before < 150.0        # 30 x 4 MB (x2 for the client's copy) not held


def _genuine_result(ros):
    req = EvaluateMlcc.Request(include_motion=True)
    req.task.named_configuration = 'B'
    req.task.control_period = Duration(sec=1)
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
    assert res.error_code == 0 and res.motion.complete, res.error_msg
    return res


def test_forged_or_malformed_results_do_not_reach_the_plan(ros):
    """N2: a peer publishing on mlcc_result (latched) neither kills the planner nor plans."""
    from ffsm_analysis.nodes.analysis_node import LATCHED
    from ffsm_analysis.nodes.planner_node import PlannerNode
    from ffsm_msgs.srv import PlanMotion

    planner = ros['planner']
    start = planner.published
    genuine = _genuine_result(ros)
    forged = _genuine_result(ros)
    deadline = time.monotonic() + 30            # both genuine results republished (latched)
    while planner.published < start + 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert planner.published == start + 2
    published = planner.published
    malformed = MlccResult()
    malformed.motion.complete = True
    malformed.motion.joint_trajectory.joint_names = ['j'] * 7
    malformed.motion.joint_trajectory.points = [type(
        genuine.motion.joint_trajectory.points[0])()]               # empty positions
    for p in forged.motion.joint_trajectory.points:                 # a different, made-up plan
        p.positions = [v + 0.3 for v in p.positions]
    pub = ros['client'].create_publisher(MlccResult, ros['ns'] + '/mlcc_result', LATCHED)
    try:
        for msg in (malformed, forged):      # one at a time: the topic keeps only the last
            rejected = planner.rejected_results
            pub.publish(msg)
            deadline = time.monotonic() + 30
            while planner.rejected_results == rejected and time.monotonic() < deadline:
                time.sleep(0.05)
            assert planner.rejected_results == rejected + 1
        assert planner.published == published                       # nothing republished
        # A planner started while the malformed message is latched survives it too (before
        # the fix every restarted planner died on it).
        fresh = PlannerNode(context=ros['ctx'], namespace=ros['ns'].strip('/') + '_b',
                            parameter_overrides=[])
        fresh._on_result(malformed)
        assert fresh.rejected_results == 1
        fresh.destroy_node()
    finally:
        ros['client'].destroy_publisher(pub)
    req = PlanMotion.Request(payload_lambda=0.1)
    req.task.named_configuration = 'B'
    req.task.control_period = Duration(sec=1)
    assert call(ros, PlanMotion, ros['ns'] + '/plan_motion', req).error_code == 0


def test_parameters_are_read_only_unless_applied(ros, tmp_path):
    """N5: a peer's set_parameters on a bound, output_root or the model is refused (it was
    accepted, reported back and never applied); the live ones are validated."""
    from rclpy.parameter import Parameter

    from ffsm_analysis.nodes import ConfigurationError
    from ffsm_analysis.nodes.planner_node import PlannerNode

    analysis, planner = ros['analysis'], ros['planner']
    for node, name, value in ((analysis, 'max_particles', 10**6),
                              (analysis, 'output_root', '/'), (analysis, 'scenario', 'paper'),
                              (analysis, 'robot_description', '<robot/>'),
                              (planner, 'record_bag', '/etc'), (planner, 'output_root', '/')):
        res = node.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful and 'read-only' in res.reason, (name, res.reason)
    assert analysis.bounds.max_particles == 200
    bad = planner.set_parameters([Parameter('playback_rate', value=-5.0)])[0]
    assert not bad.successful and 'playback_rate' in bad.reason
    assert planner.set_parameters([Parameter('playback_rate', value=2.0)])[0].successful
    assert planner.set_parameters([Parameter('playback_rate', value=0.0)])[0].successful
    assert analysis.set_parameters([Parameter('publish_motion_in_result',
                                              value=True)])[0].successful
    # record_bag outside output_root: the planner does not start (one line, no bags anywhere).
    with pytest.raises(ConfigurationError, match='record_bag'):
        PlannerNode(context=ros['ctx'], namespace='ffsm_bag_out', parameter_overrides=[
            Parameter('scenario', value=SCENARIO), Parameter('record_bag', value='/tmp'),
            Parameter('output_root', value=str(tmp_path / 'root'))])
    inside = PlannerNode(context=ros['ctx'], namespace='ffsm_bag_in', parameter_overrides=[
        Parameter('scenario', value=SCENARIO), Parameter('record_bag', value='bags'),
        Parameter('output_root', value=str(tmp_path / 'root'))])
    assert inside.bag_folder == (tmp_path / 'root' / 'bags').resolve()
    inside.destroy_node()


def test_sros2_policy_lists_exactly_what_the_nodes_serve(ros):
    """The shipped SROS2 policy (config/sros2/ffsm_policy.xml) is not stale: its analysis and
    planner enclaves allow the services, actions and topics the live nodes have, no more."""
    import xml.etree.ElementTree as ET

    policy = ET.parse(Path(__file__).resolve().parents[1] / 'config' / 'sros2'
                      / 'ffsm_policy.xml').getroot()

    def allowed(node, kind, attr):
        prof = policy.find(f".//enclave[@path='/ffsm/{node}']/profiles/profile")
        return {e.text for group in prof.findall(kind + 's') if group.get(attr) == 'ALLOW'
                for e in group}

    ns = ros['ns']
    for name, node in (('analysis', ros['analysis']), ('planner', ros['planner'])):
        services = {s for s, _ in node.get_service_names_and_types_by_node(name, ns)
                    if '/_action/' not in s and not s.startswith(f'{ns}/{name}/')}
        assert {f'{ns}/{s}' for s in allowed(name, 'service', 'reply')} == services, name
        actions = {s.split('/_action/')[0] for s, _ in node.get_service_names_and_types_by_node(
            name, ns) if '/_action/' in s}
        assert {f'{ns}/{a}' for a in allowed(name, 'action', 'execute')} == actions, name
        topics = {t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)
                  if '/_action/' not in t}
        listed = {t if t.startswith('/') else f'{ns}/{t}'
                  for t in allowed(name, 'topic', 'publish')}
        assert topics <= listed and listed - topics <= {'/tf', '/tf_static'}, (name, topics)
