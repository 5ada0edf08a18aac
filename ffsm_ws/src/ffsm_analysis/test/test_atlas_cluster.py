"""Capacity atlas on real engines (system tier): process pool, a Dask cluster of separate
``dask scheduler`` / ``dask worker`` processes with a worker killed mid-run, and a command-line
study killed with SIGKILL and resumed.

Every engine must give the serial table exactly (each cell's floats depend only on its inputs).
Cells use the paper scenario at its own 0.1 s control period (about 0.2 s per cell), so a run of
12 cells lasts long enough for a kill to land while cells are still pending; waits are on events
(files, processes), with generous timeouts for a loaded 2-core machine.
"""

import os
from pathlib import Path
import re
import signal
import socket
import subprocess
import sys
import time

import pytest

import ffsm_analysis
from ffsm_analysis.atlas import AtlasSpec, GoalGrid, read_atlas, run_atlas, same_cells
from ffsm_analysis.parallel import DaskExecutor, ProcessExecutor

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
    cmd = [sys.executable, '-m', 'ffsm_analysis.atlas_cli', '--scenario', SCEN, '--output',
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
