"""Capacity atlas on real engines (system tier): process pool, a Dask cluster of separate
``dask scheduler`` / ``dask worker`` processes with a worker killed mid-run, and a command-line
study killed with SIGKILL and resumed.

Every engine must give the serial table exactly (each cell's floats depend only on its inputs).
Cells use the paper scenario at its own 0.1 s control period (about 0.2 s per cell), so a run of
12 cells lasts long enough for a kill to land while cells are still pending; waits are on events
(files, processes), with generous timeouts for a loaded 2-core machine.
"""

import json
import os
from pathlib import Path
import re
import signal
import socket
import subprocess
import sys
import threading
import time

import pyarrow.parquet as pq
import pytest

import ffsm_analysis
from ffsm_analysis.scenario.parallel import DaskExecutor, ProcessExecutor
from ffsm_analysis.study.atlas import AtlasSpec, GoalGrid, read_atlas, run_atlas, same_cells

SCEN = 'paper'
GRID = GoalGrid('box', (-1.0, -0.5, 0.0), (1.0, 0.5, 0.0), (2, 2, 1))     # 4 goals


def spec():
    # 4 goals x 3 configurations (A, B and one IK-solved seed)
    return AtlasSpec(SCEN, GRID, configurations=('A', 'B'), ik_seeds=1, seed=3)


@pytest.fixture(scope='module')
def serial(tmp_path_factory):
    out = tmp_path_factory.mktemp('serial') / 'atlas'
    r = run_atlas(spec(), out, chunk_size=1)
    assert r.n_cells == 12 and r.cells_done == 12
    return read_atlas(out)


def _env():
    env = dict(os.environ)
    pkg = str(Path(ffsm_analysis.__file__).resolve().parents[1])
    env['PYTHONPATH'] = pkg + os.pathsep + env.get('PYTHONPATH', '')
    return env


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _wait(predicate, timeout, what):
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.05)


def test_process_pool_gives_the_serial_table(serial, tmp_path):
    with ProcessExecutor(2, scenario=SCEN) as ex:
        r = run_atlas(spec(), tmp_path / 'pool', ex, chunk_size=2)
    assert r.cells_computed == 12
    assert same_cells(read_atlas(tmp_path / 'pool'), serial)


def _dask_cli(name):
    exe = Path(sys.executable).with_name('dask')
    return [str(exe)] if exe.exists() else [sys.executable, '-m', 'distributed.cli.dask_' + name]


def test_dask_cluster_of_processes_survives_a_killed_worker(serial, tmp_path):
    pytest.importorskip('distributed', reason='dask.distributed is not installed')
    from distributed import Client

    port = _free_port()
    address = f'tcp://127.0.0.1:{port}'
    procs = []
    client = None
    log = open(tmp_path / 'dask.log', 'wb')
    try:
        procs.append(subprocess.Popen(
            _dask_cli('scheduler') + ['scheduler', '--host', '127.0.0.1', '--port', str(port),
                                      '--no-dashboard'],
            env=_env(), stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        for _ in range(2):
            procs.append(subprocess.Popen(
                _dask_cli('worker') + ['worker', address, '--nthreads', '1', '--nworkers', '1',
                                       '--no-nanny', '--no-dashboard'],
                env=_env(), stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        client = Client(address, timeout=60)
        client.wait_for_workers(2, timeout=120)
        pids = set(client.run(os.getpid).values())
        assert pids == {p.pid for p in procs[1:]}         # the workers are our processes
        victim = procs[1]
        killed = []

        def progress(done, total, best, elapsed, computed):
            if not killed:
                os.kill(victim.pid, signal.SIGKILL)       # mid-run: 11 cells to go
                killed.append(done)

        with DaskExecutor(client) as ex:
            assert ex.workers == 2
            r = run_atlas(spec(), tmp_path / 'dask', ex, chunk_size=1, progress=progress)
        assert killed and killed[0] < 12 and victim.wait(30) == -signal.SIGKILL
        _wait(lambda: len(client.scheduler_info()['workers']) == 1, 60, 'the worker loss')
        assert r.cells_done == r.cells_computed == 12 and not r.canceled
        assert same_cells(read_atlas(tmp_path / 'dask'), serial)
    finally:
        if client is not None:
            client.close()
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(30)
        log.close()


def test_a_cli_study_killed_with_sigkill_resumes_to_the_uninterrupted_table(serial, tmp_path):
    out = tmp_path / 'killed'
    cmd = [sys.executable, '-m', 'ffsm_analysis.cli.atlas', '--scenario', SCEN, '--output',
           str(out), '--lower=-1,-0.5,0', '--upper=1,0.5,0', '--points', '2,2,1',
           '--configuration', 'A', 'B', '--ik-seeds', '1', '--seed', '3', '--chunk-size', '1',
           '--quiet']
    p = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         start_new_session=True)
    try:
        cells = out / 'cells'
        _wait(lambda: cells.is_dir() and len(list(cells.glob('chunk-*'))) >= 2
              or p.poll() is not None, 300, 'two stored chunks')
        os.killpg(p.pid, signal.SIGKILL)
    finally:
        p.wait(30)
    assert p.returncode == -signal.SIGKILL, p.stderr.read().decode()[-2000:]
    before = len(list(cells.glob('chunk-*')))
    assert 2 <= before < 12 and not (out / 'summary.json').exists()
    done = subprocess.run(cmd + ['--resume'], env=_env(), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    computed = int(re.search(r'"cells_computed": (\d+)', done.stdout).group(1))
    assert computed == 12 - before                        # nothing finished is recomputed
    assert same_cells(read_atlas(out), serial)


def _start_node(ns, root):
    return subprocess.Popen(
        [sys.executable, '-m', 'ffsm_analysis.nodes.analysis_node', '--ros-args', '-r',
         f'__ns:=/{ns}', '-p', f'scenario:={SCEN}', '-p', f'output_root:={root}', '-p',
         'max_workers:=1'], env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True)


def test_a_node_killed_with_sigkill_mid_atlas_resumes_to_the_uninterrupted_table(tmp_path):
    """SIGKILL of the analysis node after its first stored chunk; a new node resumes the store."""
    import rclpy
    from rclpy.action import ActionClient

    from ffsm_msgs.action import ComputeAtlas

    grid = GoalGrid('box', (-1.0, -0.5, 0.0), (1.0, 0.5, 0.0), (3, 3, 1))
    run_atlas(AtlasSpec(SCEN, grid, configurations=('A', 'B')), tmp_path / 'core', chunk_size=4)
    core = read_atlas(tmp_path / 'core').drop_columns(['inputs_hash'])
    ns, root = 'ffsm_atlas_kill', tmp_path / 'root'
    goal = ComputeAtlas.Goal(box_lower=[-1.0, -0.5, 0.0], box_upper=[1.0, 0.5, 0.0],
                             box_points=[3, 3, 1], configurations=['A', 'B'],
                             output_name='killed')
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    client = rclpy.create_node('ffsm_atlas_kill_client', context=ctx)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(client)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    proc = _start_node(ns, root)
    try:
        action = ActionClient(client, ComputeAtlas, f'/{ns}/compute_atlas')
        assert action.wait_for_server(timeout_sec=120.0), 'node did not come up'
        action.send_goal_async(goal)
        cells = root / 'killed' / 'cells'
        _wait(lambda: cells.is_dir() and len(list(cells.glob('chunk-*'))) >= 1
              or proc.poll() is not None, 300, 'a stored chunk')
        os.killpg(proc.pid, signal.SIGKILL)
        assert proc.wait(30) == -signal.SIGKILL
        before = pq.read_table(cells).num_rows             # stored when it was killed
        assert 0 < before < 18          # (the old client is left to its node: see ros_graph)
        # A fresh node on the same store (another namespace: the killed node's graph entries
        # linger until their DDS lease ends, and a node refuses a name in use).
        proc = _start_node(ns + '_2', root)
        action = ActionClient(client, ComputeAtlas, f'/{ns}_2/compute_atlas')
        assert action.wait_for_server(timeout_sec=120.0), 'node did not come back'
        goal.resume = True
        handle = action.send_goal_async(goal)
        _wait(handle.done, 120, 'the goal accepted')
        res_future = handle.result().get_result_async()
        _wait(res_future.done, 300, 'the resumed atlas')
        res = res_future.result().result
        assert res.error_code == 0, res.error_msg
        assert json.loads((root / 'killed' / 'atlas.json').read_text())['n_cells'] == 18
        assert res.cells_done == 18 and res.cells_computed == 18 - before
        got = read_atlas(root / 'killed').drop_columns(['inputs_hash'])
        assert same_cells(got, core)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(30)
        executor.shutdown()
        client.destroy_node()
        rclpy.shutdown(context=ctx)
