"""Hostile requests against a live analysis node: refused fast, nothing written or connected.

Each case is one of the reported attacks (issue "Security and robustness"); every one of them
was accepted (or hung, or wrote files) before the fix.
"""

import math
from pathlib import Path
import signal
import socket
import subprocess
import sys
import threading
import time

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
import numpy as np
import pytest
from ros_graph import Rejected, call, ros_graph, run_action

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.nodes import HARD_DEADLINE_S, UNIQUE_NAME_WAIT_S
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.action import AnalyzeCapacity
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import InitialConfigurationResult, MlccResult, PayloadSpec, PsoSettings
from ffsm_msgs.msg import SearchSettings as SearchMsg
from ffsm_msgs.srv import (
    CheckPayloadFeasibility,
    EvaluateMlcc,
    OptimizeInitialConfiguration,
    PlanMotion,
    SolveInitialConfiguration,
)

SCENARIO = 'variant_base_inertia'
INVALID = MlccResult.INVALID_REQUEST


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    root = tmp_path_factory.mktemp('root') / 'output'
    with ros_graph(SCENARIO, root, namespace='ffsm_sec') as graph:
        graph['outside'] = root.parent
        yield graph


def _files_outside(root: Path, top: Path) -> list[Path]:
    return [p for p in top.rglob('*') if p.is_file() and root not in p.parents]


class Listener:
    """A loopback TCP server that records whether anybody connected to it."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(('127.0.0.1', 0))
        self.sock.listen(1)
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.connections = 0
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stop:
            try:
                conn, _ = self.sock.accept()
                self.connections += 1
                conn.close()
            except OSError:
                pass

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=2)
        self.sock.close()


def _opt(**pso):
    req = OptimizeInitialConfiguration.Request()
    req.task.control_period = Duration(sec=1)
    req.pso = [PsoSettings(particles=2, generations=1, workers=1, seed=3, **pso)]
    return req


def test_request_cannot_name_a_dask_scheduler(ros):
    listener = Listener()
    try:
        t0 = time.monotonic()
        name = ros['ns'] + '/optimize_initial_configuration'
        res = call(ros, OptimizeInitialConfiguration, name, _opt(scheduler_address=f'tcp://127.0.0.1:{listener.port}')).result
        assert res.error_code == INVALID and 'pso.scheduler_address' in res.error_msg
        assert time.monotonic() - t0 < 30.0        # a loaded machine; the PSO takes minutes
        goal = OptimizeAction.Goal(pso=_opt(scheduler_address=f'127.0.0.1:{listener.port}').pso)
        wrapped = run_action(ros, OptimizeAction, ros['ns'] + '/optimize_initial_configuration',
                             goal)
        assert isinstance(wrapped, Rejected) and 'pso.scheduler_address' in wrapped.reason
        time.sleep(0.3)
        assert listener.connections == 0
    finally:
        listener.close()


@pytest.mark.parametrize('output_dir,reason', [
    ('../../escaped', 'output_dir'), ('/tmp/ffsm_abs', 'relative'), ('a/../../b', '..'),
    ('~/x', 'relative'), ('.hidden', 'segment'), ('a/b/c/d/e', 'segments'),
    ('link_out/x', 'outside'),
])
def test_output_dir_must_stay_inside_the_output_root(ros, output_dir, reason):
    root = Path(ros['output_root'])
    root.mkdir(parents=True, exist_ok=True)
    escape = ros['outside'] / 'target'
    escape.mkdir(exist_ok=True)
    link = root / 'link_out'
    if not link.exists():
        link.symlink_to(escape)
    goal = AnalyzeCapacity.Goal(configurations=1, lambda_grid_points=2, output_dir=output_dir)
    goal.task.control_period = Duration(sec=1)
    t0 = time.monotonic()
    res = run_action(ros, AnalyzeCapacity, ros['ns'] + '/analyze_capacity', goal)
    # Rejected in the goal callback (N1), the reason on goal_rejections.
    assert isinstance(res, Rejected) and reason in res.reason, res
    assert time.monotonic() - t0 < 30.0         # refused (no files below), on a loaded machine
    assert _files_outside(root, ros['outside']) == []
    assert not Path('/tmp/ffsm_abs').exists()


def test_file_valued_output_dir_fails_before_the_sweep(ros):
    root = Path(ros['output_root'])
    root.mkdir(parents=True, exist_ok=True)
    (root / 'a_file').write_text('x')
    goal = AnalyzeCapacity.Goal(configurations=1, lambda_grid_points=2, output_dir='a_file')
    res = run_action(ros, AnalyzeCapacity, ros['ns'] + '/analyze_capacity', goal)
    assert isinstance(res, Rejected) and 'not a folder' in res.reason


def test_empty_output_dir_is_a_fresh_folder_in_the_root(ros):
    goal = AnalyzeCapacity.Goal(configurations=1, seed=1, lambda_grid_points=2)
    goal.task.control_period = Duration(sec=1)
    res = run_action(ros, AnalyzeCapacity, ros['ns'] + '/analyze_capacity', goal,
                     timeout=180).result
    assert res.error_code == 0, res.error_msg
    out = Path(res.output_dir)
    assert out.parent == Path(ros['output_root']).resolve() and out.name.startswith('sweep-')
    assert (out / 'sweep.json').is_file()


def _mlcc(**task):
    req = EvaluateMlcc.Request()
    req.task.control_period = Duration(sec=1)
    for k, v in task.items():
        setattr(req.task, k, v)
    return req


@pytest.mark.parametrize('make,field', [
    (lambda: _mlcc(q_ini=[4.0] + [0.0] * 6), "task.q_ini: joint 'joint1'"),
    (lambda: _mlcc(q_ini=[0.0] * 6 + [100.0]), "task.q_ini: joint 'joint7'"),
    (lambda: _mlcc(q_ini=[0.0, 1e300] + [0.0] * 5), "joint 'joint2'"),
    (lambda: _mlcc(q_seed=[0.0, 0.0, 7.0, 0.0, 0.0, 0.0, 0.0], named_configuration=''),
     "task.q_seed: joint 'joint3'"),
    (lambda: _mlcc(control_period=Duration(sec=0, nanosec=1000)), 'max_task_samples'),
])
def test_joint_values_and_sizes_are_checked(ros, make, field):
    req = make()
    if len(req.task.q_seed):
        req.task.ee_pose_ini = []
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
    assert res.error_code == INVALID and field in res.error_msg, res.error_msg


@pytest.mark.parametrize('spec,field', [
    (dict(nominal_mass=1e300), 'payload.nominal_mass'),
    (dict(com=Point(x=1e9)), 'payload.com'),
    (dict(coeff_x=[0.0] * 40), 'payload.coeff_x'),
])
def test_implausible_payloads_are_refused(ros, spec, field):
    req = _mlcc(named_configuration='A')
    req.payload = [PayloadSpec(**spec)]
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
    assert res.error_code == INVALID and field in res.error_msg, res.error_msg
    feas = CheckPayloadFeasibility.Request(task=req.task, payload=req.payload, payload_lambda=0.5)
    res = call(ros, CheckPayloadFeasibility, ros['ns'] + '/check_payload_feasibility',
               feas).result
    assert res.error_code == INVALID and field in res.error_msg


def test_unbounded_effort_is_refused_quickly(ros):
    t0 = time.monotonic()
    ik = call(ros, SolveInitialConfiguration, ros['ns'] + '/solve_initial_configuration',
              SolveInitialConfiguration.Request(max_iterations=2**32 - 1, tolerance=1e-3))
    assert ik.error_code == INVALID and 'max_iterations' in ik.error_msg
    ik = call(ros, SolveInitialConfiguration, ros['ns'] + '/solve_initial_configuration',
              SolveInitialConfiguration.Request(tolerance=1e-300))
    assert ik.error_code == INVALID and 'tolerance' in ik.error_msg
    req = _mlcc(named_configuration='A')
    req.search = [SearchMsg(initial_step=1e-6)]
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
    assert res.error_code == INVALID and 'search.initial_step' in res.error_msg
    for pso, field in [(dict(particles=10**6), 'pso.particles'),
                       (dict(generations=2**32 - 1), 'pso.generations'),
                       (dict(workers=2**32 - 1), 'pso.workers')]:
        req = _opt()
        req.pso[0] = PsoSettings(**{**dict(particles=2, generations=1, workers=1), **pso})
        res = call(ros, OptimizeInitialConfiguration,
                   ros['ns'] + '/optimize_initial_configuration', req).result
        assert res.error_code == INVALID and field in res.error_msg, res.error_msg
    for kw, field in [(dict(configurations=2**32 - 1), 'configurations'),
                      (dict(lambda_grid_points=2**32 - 1), 'lambda_grid_points')]:
        res = run_action(ros, AnalyzeCapacity, ros['ns'] + '/analyze_capacity',
                         AnalyzeCapacity.Goal(**kw))
        assert isinstance(res, Rejected) and field in res.reason
    assert time.monotonic() - t0 < 120.0        # each of these would run for hours


def test_cancel_takes_effect_within_one_particle(ros):
    goal = OptimizeAction.Goal()
    goal.task.control_period = Duration(sec=0, nanosec=100_000_000)      # 801 samples
    goal.pso = [PsoSettings(particles=200, generations=2, workers=1, seed=3)]
    wrapped = run_action(ros, OptimizeAction, ros['ns'] + '/optimize_initial_configuration',
                         goal, cancel_after_accept=True)
    res = wrapped.result.result
    # The first generation (200 particles, tens of seconds) was never completed.
    assert res.error_code == InitialConfigurationResult.CANCELED and res.canceled
    assert res.generations_done == 0 and res.evaluations == 0


def test_incompetent_motion_is_complete_and_flagged(ros):
    # 0.01 deg/s rate limit: infeasible even without payload.
    from ffsm_msgs.msg import ConstraintLimits

    req = _mlcc(named_configuration='A')
    req.include_motion = True
    req.limits = [ConstraintLimits(qdot_max=[math.radians(0.01)] * 7)]
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result
    assert res.error_code == 0 and not res.competent
    m = res.motion
    assert m.complete and not m.feasible
    assert len(m.joint_trajectory.points) == 81          # the whole 80 s task at dt = 1 s
    assert res.binding.kind == res.binding.KIND_JOINT_RATE
    assert math.isfinite(res.binding.time)
    # A feasible plan says so as well.
    plan = PlanMotion.Request(payload_lambda=0.0)
    plan.task.named_configuration = 'B'
    plan.task.control_period = Duration(sec=1)
    out = call(ros, PlanMotion, ros['ns'] + '/plan_motion', plan)
    assert out.error_code == 0 and out.motion.complete and out.motion.feasible


def test_good_request_is_still_answered_correctly(ros):
    res = call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc',
               _mlcc(named_configuration='B')).result
    sc = load_scenario(SCENARIO)
    tracker = TrajectoryTracker(sc.system, sc.task(sc.configuration('B'), dt=1.0), sc.limits)
    core = evaluate_mlcc(tracker, sc.payload, sc.search)
    assert res.error_code == 0 and res.lambda_max == core.lambda_max > 0.0
    assert np.isfinite(res.tau_max)


def test_operator_parameters_set_the_bounds(ros, tmp_path):
    # Default bound 1000 iterations: refused on the default node ...
    ik = call(ros, SolveInitialConfiguration, ros['ns'] + '/solve_initial_configuration',
              SolveInitialConfiguration.Request(max_iterations=2000))
    assert ik.error_code == INVALID and 'max_ik_iterations' in ik.error_msg
    # ... accepted where the operator widened it, refused where they tightened it.
    with ros_graph(SCENARIO, tmp_path, namespace='ffsm_wide', max_ik_iterations=5000,
                   min_ik_tolerance=1e-2) as graph:
        name = '/ffsm_wide/solve_initial_configuration'
        ik = call(graph, SolveInitialConfiguration, name,
                  SolveInitialConfiguration.Request(max_iterations=2000, tolerance=0.05))
        assert ik.error_code in (0, 2) and ik.iterations >= 1
        ik = call(graph, SolveInitialConfiguration, name,
                  SolveInitialConfiguration.Request(max_iterations=6000, tolerance=0.05))
        assert ik.error_code == INVALID and 'max_ik_iterations' in ik.error_msg
        ik = call(graph, SolveInitialConfiguration, name,
                  SolveInitialConfiguration.Request(max_iterations=10, tolerance=1e-3))
        assert ik.error_code == INVALID and 'min_ik_tolerance' in ik.error_msg


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f'/proc/{pid}/task').iterdir():
        text = (task / 'children').read_text().split()
        out += [int(c) for c in text]
    return out


def _gone(pid: int) -> bool:
    try:
        return Path(f'/proc/{pid}/stat').read_text().split()[2] == 'Z'
    except OSError:
        return True


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT], ids=['SIGTERM', 'SIGINT'])
def test_busy_node_stops_on_signal_and_its_workers_die(tmp_path, sig):
    """A node in the middle of a 2-worker optimization ends within seconds of SIGTERM/SIGINT."""
    import rclpy

    ns = f'ffsm_sig_{sig.name.lower()}'
    log = tmp_path / 'node.log'            # on a failure: the node's log and stacks say why
    with open(log, 'w') as out:
        proc = subprocess.Popen(
            [sys.executable, '-m', 'ffsm_analysis.nodes.analysis_node', '--ros-args',
             '-r', f'__ns:=/{ns}', '-p', f'scenario:={SCENARIO}', '-p',
             f'output_root:={tmp_path}'], stdout=out, stderr=subprocess.STDOUT)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    client = rclpy.create_node('ffsm_sig_client', context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(client)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        from rclpy.action import ActionClient

        action = ActionClient(client, OptimizeAction, f'/{ns}/optimize_initial_configuration')
        assert action.wait_for_server(timeout_sec=120.0), 'node did not come up'
        goal = OptimizeAction.Goal()
        goal.task.control_period = Duration(sec=0, nanosec=100_000_000)
        goal.pso = [PsoSettings(particles=200, generations=5, workers=2, seed=3)]
        action.send_goal_async(goal)
        deadline = time.monotonic() + 120
        workers: list[int] = []
        while len(workers) < 2:          # the pool is up and evaluating particles
            assert time.monotonic() < deadline and proc.poll() is None
            workers = [c for c in _children(proc.pid)
                       if 'spawn_main' in Path(f'/proc/{c}/cmdline').read_text(errors='ignore')]
            time.sleep(0.2)
        time.sleep(1.0)
        t0 = time.monotonic()
        proc.send_signal(sig)
        # It ends: without the shutdown path this hangs for good.  The bound leaves a loaded
        # machine (three parallel jobs on 2 cores) 20 s over the node's own hard deadline.
        try:
            proc.wait(timeout=HARD_DEADLINE_S + 40.0)
        except subprocess.TimeoutExpired:
            pytest.fail(f'the node outlived {sig.name} by 40 s; its log:\n'
                        f'{log.read_text(errors="replace")[-6000:]}')
        assert time.monotonic() - t0 < HARD_DEADLINE_S + 20.0, log.read_text()[-4000:]
        deadline = time.monotonic() + 30
        while not all(_gone(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert all(_gone(w) for w in workers), 'worker processes outlived their node'
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        executor.shutdown()
        client.destroy_node()
        rclpy.shutdown(context=ctx)


HANGING_NODE = '''
import sys, time
from ffsm_analysis import nodes
def make_node():
    print('ready', flush=True)
    time.sleep(600)             # never returns: the spin never starts, nothing ends the process
nodes.spin(make_node, 1, sys.argv[1:])
'''


def test_signal_ends_a_process_whose_spin_never_returns():
    """SIGTERM ends a node process within HARD_DEADLINE_S even if no callback ever returns.

    rclpy's handler shuts the context down, which cannot interrupt a blocked main thread; the
    deadline thread armed by ``nodes.spin`` ends the process anyway (without it this hangs).
    """
    proc = subprocess.Popen([sys.executable, '-c', HANGING_NODE], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout.readline().strip() == 'ready'
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=HARD_DEADLINE_S + 40.0)
        elapsed = time.monotonic() - t0
        # Not before the deadline (a clean exit would mean the test proves nothing), and not
        # much after it (the deadline thread fired; 20 s of headroom for a loaded machine).
        assert HARD_DEADLINE_S - 1.0 < elapsed < HARD_DEADLINE_S + 20.0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_second_node_of_the_same_name_refuses_to_start(tmp_path):
    """N8: a second /<ns>/analysis used to take over the services silently; now it exits 1."""
    from conftest import separate_domain_env

    ns = 'ffsm_twin'
    cmd = [sys.executable, '-m', 'ffsm_analysis.nodes.analysis_node', '--ros-args',
           '-r', f'__ns:=/{ns}', '-p', f'scenario:={SCENARIO}', '-p',
           f'output_root:={tmp_path}']
    env = separate_domain_env(3)
    log = tmp_path / 'first.log'
    with open(log, 'w') as out:
        first = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
    # Discovery on a loaded 2-core machine can take longer than the default 2 s: the second
    # node watches the graph for 20 s (the operator's knob, FFSM_UNIQUE_NAME_WAIT_S). The first
    # keeps the default, and the second starts only once the first has logged its start-up and
    # its own 2 s watch is over (else the first could see the second and give up too).
    env = {**env, 'FFSM_UNIQUE_NAME_WAIT_S': '20'}
    try:
        deadline = time.monotonic() + 120.0
        while 'joints; output_root' not in log.read_text() and time.monotonic() < deadline:
            assert first.poll() is None, log.read_text()[-2000:]
            time.sleep(0.2)
        time.sleep(UNIQUE_NAME_WAIT_S + 3.0)
        assert first.poll() is None, log.read_text()[-2000:]
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
        assert second.returncode == 1, second.stderr[-2000:]
        assert 'another node with this name' in second.stderr
        assert second.stderr.count('\n') <= 30 and 'Traceback' not in second.stderr
        assert first.poll() is None       # the first one keeps serving
    finally:
        first.send_signal(signal.SIGTERM)
        try:
            first.wait(timeout=HARD_DEADLINE_S + 40.0)
        except subprocess.TimeoutExpired:
            first.kill()


def _node_rss_mb(pid: int) -> float:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    raise AssertionError(f'no VmRSS for {pid}')


FLOOD = 20     # goals per flood (the 40 take ~3.5 min here; the mark is reached sooner)


@pytest.mark.slow
def test_a_flood_of_refused_goals_leaves_a_high_water_mark_not_a_leak(tmp_path):
    """Issue #31: floods of goals of two 2-million-element arrays each, refused at goal time.

    rclpy deserializes every goal before the callback sees it, so the node process grows by
    what the allocator keeps of the largest bursts (about 200 MB measured, 183 -> 384 MB); a
    second identical flood must reuse that memory, not add to it (< 20 MB): a high-water mark.
    """
    import array

    import rclpy
    from rclpy.action import ActionClient

    ns = 'ffsm_flood'
    log = tmp_path / 'node.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen(
            [sys.executable, '-m', 'ffsm_analysis.nodes.analysis_node', '--ros-args',
             '-r', f'__ns:=/{ns}', '-p', f'scenario:={SCENARIO}', '-p',
             f'output_root:={tmp_path}'], stdout=out, stderr=subprocess.STDOUT)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    client = rclpy.create_node('ffsm_flood_client', context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(client)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    big = array.array('d', [0.5]) * 2_000_000                # 16 MB per array

    def flood(count: int) -> None:
        for _ in range(count):
            goal = OptimizeAction.Goal()
            goal.pso = [PsoSettings(particles=2, generations=1, q_r_min=big, q_r_max=big)]
            handle = action.send_goal_async(goal)
            deadline = time.monotonic() + 60
            while not handle.done():
                assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
                time.sleep(0.02)
            assert not handle.result().accepted
        time.sleep(5.0)                                      # the node frees what it can

    try:
        action = ActionClient(client, OptimizeAction, f'/{ns}/optimize_initial_configuration')
        assert action.wait_for_server(timeout_sec=120.0), 'node did not come up'
        flood(2)
        start = _node_rss_mb(proc.pid)
        flood(FLOOD)
        first = _node_rss_mb(proc.pid)
        flood(FLOOD)
        second = _node_rss_mb(proc.pid)
        print(f'node RSS: {start:.0f} -> {first:.0f} -> {second:.0f} MB')
        assert first - start < 400.0, (start, first)        # bounded by the bursts, not 40x
        assert second - first < 20.0, (start, first, second)
        assert proc.poll() is None                           # it kept serving
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        executor.shutdown()
        client.destroy_node()
        rclpy.shutdown(context=ctx)
