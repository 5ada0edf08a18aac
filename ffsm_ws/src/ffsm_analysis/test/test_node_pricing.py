"""Prices that hold, every job cancellable (issue #31, R2-R4), against a live analysis node.

R2: the per-sample costs are measured by the node at start-up (``nodes/pricing.py``); every
accepted request ends within 2x its price or is stopped there with a message saying so.
R3: ``pso.workers: 1`` is one worker process, not the node's own thread.
R4: the final evaluations (optimize_trajectory, PSO) and the atlas' chunk-size measurement
take the cancel and the deadline.  Each job type answers a cancel within 2 s with a heavy goal.
Every test here failed before the fix (no ``pricing``; cancels waited for minutes-long
particles or final evaluations).
"""

import time

from builtin_interfaces.msg import Duration
import pytest
from ros_graph import DISCOVERY_S, call, ros_graph, wait_future

from ffsm_analysis.motion.calibration import PATHS, PathCost
from ffsm_analysis.nodes import pricing
from ffsm_analysis.nodes.bounds import capacity_runs
from ffsm_msgs.action import AnalyzeCapacity, ComputeAtlas, OptimizeTrajectory
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import MlccResult, PsoSettings
from ffsm_msgs.msg import SearchSettings as SearchMsg
from ffsm_msgs.srv import EvaluateMlcc

pytestmark = pytest.mark.slow        # heavy goals and timing bounds: not the fast lane
SCENARIO = 'variant_base_inertia'
CANCEL_S = 2.0                       # a cancel is answered within this (issue #31)
RATIOS: list[tuple[str, float]] = []  # (case, real / price), printed at the end


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('pricing'), namespace='ffsm_price',
                   max_service_seconds=600.0, max_job_seconds=1e6,
                   max_atlas_cells=100000) as g:
        yield g
    for case, ratio in RATIOS:
        print(f'price check: {case}: real / price = {ratio:.3f}')


def test_costs_are_measured_at_start_up_for_every_path(ros):
    p = ros['analysis'].pricing
    assert set(p.costs) == set(PATHS)
    assert all(c.per_sample > 0.0 for c in p.costs.values())
    # The compiled kernel is an order of magnitude cheaper per sample than any Python path
    # (independent of the CPU: the same machine measured both).
    assert all(p.costs['kernel'].per_sample < p.costs[k].per_sample
               for k in ('python', 'nullspace', 'wheels'))
    assert p.costs['python'].per_sample < p.costs['nullspace'].per_sample
    assert 0.0 < p.measured_in < 30.0         # a short calibration (bound: a loaded machine)


def _mlcc(period_ns, **task):
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'A'
    req.task.control_period = Duration(sec=0, nanosec=period_ns)
    for k, v in task.items():
        setattr(req.task, k, v)
    req.search = [SearchMsg(initial_step=0.05, max_refinements=4)]
    return req


RED_TEAM = {   # the underpriced paths: Python loop (mode 2), null space, wheels
    'python loop, mode 2': _mlcc(100_000_000, tracking_mode=2),
    'nullspace kinetic_energy': _mlcc(250_000_000, redundancy_resolution='kinetic_energy'),
    'wheels attitude_hold': _mlcc(250_000_000, base_control='attitude_hold'),
}


def _price(node, req):
    """The node's own price of ``req`` (independent of the request's outcome)."""
    _, _, tracker = node._problem(req)
    st = node.compute_scenario.search
    runs = capacity_runs(0.05, 4, st.lambda_upper, len(tracker.families))
    return node.pricing.seconds([(runs, tracker.path.samples)],
                                node.pricing.tracker_path(tracker))


@pytest.mark.parametrize('case', list(RED_TEAM))
def test_accepted_requests_end_within_twice_their_price(ros, case):
    req = RED_TEAM[case]
    price = _price(ros['analysis'], req)
    t0 = time.monotonic()
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req, timeout=600).result
    real = time.monotonic() - t0
    RATIOS.append((case, real / price))
    if res.error_code == MlccResult.CANCELED:       # stopped at 2x its price (a busy machine)
        assert '2x its price' in res.error_msg, res.error_msg
    else:
        assert res.error_code == 0, res.error_msg
    # 2x the price, plus the service round trip and one block of 32 samples (a loaded machine)
    assert real <= 2.0 * price + 5.0, (real, price)


def test_a_request_is_stopped_at_twice_its_price(ros, monkeypatch):
    """Prices patched to 1/50 of what was measured: the request stops at 2x that price."""
    node = ros['analysis']
    cheap = pricing.Pricing({k: PathCost(c.per_run / 50, c.per_sample / 50)
                             for k, c in node.pricing.costs.items()})
    monkeypatch.setattr(node, 'pricing', cheap)
    req = _mlcc(50_000_000, redundancy_resolution='kinetic_energy')     # 1601 samples
    price = _price(node, req)
    t0 = time.monotonic()
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req, timeout=600).result
    real = time.monotonic() - t0
    assert res.error_code == MlccResult.CANCELED, res.error_msg
    assert 'deadline' in res.error_msg and '2x its price' in res.error_msg, res.error_msg
    assert real <= 2.0 * price + 5.0, (real, price)


def _heavy_task(task):
    task.control_period = Duration(sec=0, nanosec=10_000_000)   # 8 001 samples
    task.redundancy_resolution = 'kinetic_energy'               # the null-space path


def _cancel_latency(ros, action, name, goal, wait_s=6.0):
    """Accepted heavy goal, canceled after ``wait_s``: seconds until its result came."""
    from rclpy.action import ActionClient

    client = ActionClient(ros['client'], action, ros['ns'] + name)
    assert client.wait_for_server(timeout_sec=DISCOVERY_S)
    handle = wait_future(client.send_goal_async(goal), 60, 'goal')
    assert handle.accepted, ros['rejections'][-1:]
    time.sleep(wait_s)                 # workers started and inside their evaluations
    t0 = time.monotonic()
    handle.cancel_goal_async()
    res = wait_future(handle.get_result_async(), 600, 'result').result
    return time.monotonic() - t0, res


def test_pso_with_one_worker_answers_a_cancel(ros):
    """R3: ``pso.workers: 1`` used to run in the node's thread (cancel only between
    particles, each minutes here)."""
    goal = OptimizeAction.Goal()
    _heavy_task(goal.task)
    goal.search = [SearchMsg(initial_step=0.005)]
    goal.pso = [PsoSettings(particles=2, generations=2, workers=1, seed=3)]
    latency, res = _cancel_latency(ros, OptimizeAction, '/optimize_initial_configuration',
                                   goal)
    assert res.result.canceled and res.result.error_code == res.result.CANCELED
    assert latency < CANCEL_S, latency


def test_sweep_answers_a_cancel(ros):
    goal = AnalyzeCapacity.Goal(configurations=2, lambda_grid_points=3, output_dir='sweep')
    _heavy_task(goal.task)
    latency, res = _cancel_latency(ros, AnalyzeCapacity, '/analyze_capacity', goal)
    assert res.error_code == res.CANCELED, res.error_msg
    assert latency < CANCEL_S, latency


def test_atlas_answers_a_cancel_while_it_measures_a_cell(ros):
    """R4: the chunk-size measurement (two cells in the node) took no cancel."""
    goal = ComputeAtlas.Goal(box_lower=[-0.5, 0.0, 0.0], box_upper=[0.5, 0.0, 0.0],
                             box_points=[2, 1, 1], configurations=['A'], output_name='atlas',
                             breakdown=True)
    _heavy_task(goal.task)
    latency, res = _cancel_latency(ros, ComputeAtlas, '/compute_atlas', goal)
    assert res.error_code == res.CANCELED, res.error_msg
    assert latency < CANCEL_S, latency


def test_trajectory_optimization_answers_a_cancel(ros):
    """R4: the final evaluations (three in the core, one in the node) took no cancel."""
    goal = OptimizeTrajectory.Goal(budget=4, population=2, harmonics=1)
    _heavy_task(goal.task)
    goal.task.named_configuration = 'B'
    latency, res = _cancel_latency(ros, OptimizeTrajectory, '/optimize_trajectory', goal)
    assert res.canceled and res.error_code == res.CANCELED, res.error_msg
    assert latency < CANCEL_S, latency


def test_the_node_still_serves_after_the_cancels(ros):
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc',
               _mlcc(0, control_period=Duration(sec=1))).result
    assert res.error_code == 0, res.error_msg
