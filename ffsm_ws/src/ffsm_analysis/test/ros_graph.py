"""An in-process ROS graph (analysis + planner + a client node) and call helpers for tests."""

from __future__ import annotations

from contextlib import contextmanager
import threading
import time
from typing import Any

import rclpy
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter

from ffsm_analysis.nodes import watch_graph
from ffsm_analysis.nodes.analysis_node import LATCHED, AnalysisNode
from ffsm_analysis.nodes.planner_node import PlannerNode

# Timing in these tests (issue #19): bounds are sized for a loaded 2-core machine (three parallel
# jobs), where discovery and a short service call can take seconds; what a test proves is never
# that something is fast on an idle machine, only that it ends (a hang) or that it does not wait
# for work it must not do (a bound far below that work's duration).
DISCOVERY_S = 60.0         # wait_for_service / wait_for_server


@contextmanager
def ros_graph(scenario: str, output_root: Any, namespace: str = 'ffsm',
              shared: dict[str, Any] | None = None, **analysis_params: Any):
    """Analysis and planner nodes on their own context; yields a dict of handles.

    ``shared`` parameters go to both nodes (as the launch file does), the others to the
    analysis node only.
    """
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    params = [Parameter('scenario', value=scenario)] + [
        Parameter(k, value=v) for k, v in (shared or {}).items()]
    extra = [Parameter(k, value=v) for k, v in analysis_params.items()]
    analysis = AnalysisNode(context=ctx, namespace=namespace, parameter_overrides=params + [
        Parameter('output_root', value=str(output_root))] + extra)
    planner = PlannerNode(context=ctx, namespace=namespace, parameter_overrides=params)
    for node in (analysis, planner):          # as spin() does (issue #31, R5)
        watch_graph(node)
    client = rclpy.create_node('ffsm_test_client', context=ctx)
    # Every goal rejection the analysis node explains, in arrival order (volatile: no history).
    rejections: list[str] = []
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    client.create_subscription(String, f'/{namespace}/goal_rejections',
                               lambda m: rejections.append(m.data),
                               QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    executor = MultiThreadedExecutor(num_threads=4, context=ctx)
    for n in (analysis, planner, client):
        executor.add_node(n)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        yield {'ctx': ctx, 'client': client, 'planner': planner, 'analysis': analysis,
               'output_root': output_root, 'ns': '/' + namespace, 'rejections': rejections}
    finally:
        executor.shutdown()
        for n in (analysis, planner, client):
            n.destroy_node()
        rclpy.shutdown(context=ctx)
        thread.join(timeout=5)


def wait_future(future: Any, timeout: float, what: str) -> Any:
    """Poll an rclpy future until done (the executor thread completes it)."""
    deadline = time.monotonic() + timeout
    while not future.done():
        assert time.monotonic() < deadline, f'{what} timed out after {timeout} s'
        time.sleep(0.005)
    return future.result()


def call(ros: dict, srv_type: Any, name: str, request: Any, timeout: float = 60.0) -> Any:
    """Call a service and wait for its response."""
    cli = _client(ros, srv_type, name, lambda: ros['client'].create_client(srv_type, name))
    assert cli.wait_for_service(timeout_sec=DISCOVERY_S), f'{name} not available'
    return wait_future(cli.call_async(request), timeout, name)


def _client(ros: dict, kind: Any, name: str, make: Any) -> Any:
    """One client per (type, name) for the graph's life, destroyed with its node.

    Destroying an action client while the executor thread is building its wait set races
    (rclpy: "Failed to add 'rcl_action_client_t' to wait set: action client pointer is
    invalid", which kills the spin thread); keeping the clients avoids it.
    """
    cache = ros.setdefault('clients', {})
    key = (kind, name)
    if key not in cache:
        cache[key] = make()
    return cache[key]


class Rejected:
    """A goal the server rejected, with the reason it published on ``goal_rejections``."""

    def __init__(self, reason: str) -> None:
        self.reason = reason

    def __repr__(self) -> str:
        return f'Rejected({self.reason!r})'


def run_action(ros: dict, action_type: Any, name: str, goal: Any, timeout: float = 120.0,
               feedback: list | None = None, cancel_after_accept: bool = False,
               cancel_after_feedback: bool = False) -> Any:
    """Send a goal, optionally cancel it at once (or at its first feedback), return the result.

    A rejected goal returns :class:`Rejected` with the newest line the analysis node published
    on ``<ns>/goal_rejections`` for this action (empty if none came within a few seconds).
    """
    from rclpy.action import ActionClient

    client = _client(ros, action_type, name,
                     lambda: ActionClient(ros['client'], action_type, name))
    reasons = ros.get('rejections', [])
    assert client.wait_for_server(timeout_sec=DISCOVERY_S), f'{name} not available'
    seen = len(reasons)
    if cancel_after_feedback and feedback is None:
        feedback = []
    fb = (lambda m: feedback.append(m.feedback)) if feedback is not None else None
    handle = wait_future(client.send_goal_async(goal, feedback_callback=fb), timeout, name)
    if not handle.accepted:
        deadline = time.monotonic() + 10.0
        while len(reasons) <= seen and time.monotonic() < deadline:
            time.sleep(0.01)
        return Rejected(reasons[-1] if len(reasons) > seen else '')
    if cancel_after_accept:
        handle.cancel_goal_async()
    result = handle.get_result_async()
    if cancel_after_feedback:
        deadline = time.monotonic() + timeout
        while not feedback and not result.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        handle.cancel_goal_async()
    return wait_future(result, timeout, name)


def wait_for(ros: dict, msg_type: Any, topic: str, predicate: Any = lambda m: True,
             timeout: float = DISCOVERY_S) -> Any:
    """The newest message on ``topic`` (latched QoS) that satisfies ``predicate``."""
    got: list = []
    sub = ros['client'].create_subscription(
        msg_type, topic, lambda m: got.append(m) if predicate(m) else None, LATCHED)
    deadline = time.monotonic() + timeout
    while not got and time.monotonic() < deadline:
        time.sleep(0.01)
    ros['client'].destroy_subscription(sub)
    assert got, f'no message on {topic}'
    return got[-1]
