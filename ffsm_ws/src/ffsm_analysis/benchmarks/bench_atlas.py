"""Capacity atlas at scale (issue #24): cells/s per core, a real Dask cluster, a projection.

Cells per second per core, a real Dask cluster of 1 and 2 workers, dask's cost per task, and a
projection to 64 and 1 000 cores.  Run from the package root (or
``make bench BENCH=bench_atlas``)::

    python benchmarks/bench_atlas.py [--scenario paper] [--goals 4,4,1] [--empty-tasks 400]

1. serial: ``N`` cells (goals x configurations A, B) in this process -> seconds per cell and
   cells per second per core (kernel path unless ``FFSM_KERNEL=python``);
2. a cluster of separate processes (``dask scheduler``, ``dask worker --nthreads 1``), 1 worker
   then 2, the same atlas with chunks sized from the measured cell -> wall time, speed-up, and a
   check that every engine stored the serial table exactly;
3. dask's own cost per task: ``T`` empty tasks through the same scheduler (submit to result);
4. the projection: with ``c`` cells/s per core, chunks of ``k`` cells (~2 s) and the scheduler's
   measured task rate ``r``, ``P`` cores give ``min(P c, r k)`` cells/s.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

try:
    import ffsm_analysis  # noqa: F401
except ImportError:  # running from the source tree without the workspace sourced
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import ffsm_analysis  # noqa: E402
from ffsm_analysis.motion import kernel  # noqa: E402
from ffsm_analysis.scenario.parallel import DaskExecutor  # noqa: E402
from ffsm_analysis.study.atlas import (  # noqa: E402
    AtlasSpec,
    GoalGrid,
    chunk_size_for,
    read_atlas,
    run_atlas,
    same_cells,
)


def _noop(x: int) -> int:
    return x


class Cluster:
    """``dask scheduler`` + ``n`` ``dask worker`` processes on localhost (random port)."""

    def __init__(self, n: int, log: Path) -> None:
        with socket.socket() as s:
            s.bind(('127.0.0.1', 0))
            port = s.getsockname()[1]
        self.address = f'tcp://127.0.0.1:{port}'
        env = dict(os.environ)
        env['PYTHONPATH'] = (str(Path(ffsm_analysis.__file__).resolve().parents[1]) + os.pathsep
                             + env.get('PYTHONPATH', ''))
        dask = str(Path(sys.executable).with_name('dask'))
        self.log = open(log, 'ab')
        kw = dict(env=env, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs = [subprocess.Popen([dask, 'scheduler', '--host', '127.0.0.1', '--port',
                                        str(port), '--no-dashboard'], **kw)]
        self.procs += [subprocess.Popen([dask, 'worker', self.address, '--nthreads', '1',
                                         '--no-nanny', '--no-dashboard'], **kw)
                       for _ in range(n)]
        from distributed import Client

        self.client = Client(self.address, timeout=60)
        self.client.wait_for_workers(n, timeout=120)

    def close(self) -> None:
        self.client.close()
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(30)
        self.log.close()


def main(argv: list[str] | None = None) -> int:
    """Print the measured and projected table; 1 if an engine's table differs from serial."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='paper')
    ap.add_argument('--goals', default='4,4,1', help='box points nx,ny,nz (offsets +-1 m)')
    ap.add_argument('--empty-tasks', type=int, default=400)
    a = ap.parse_args(argv)
    pts = tuple(int(x) for x in a.goals.split(','))
    spec = AtlasSpec(a.scenario, GoalGrid('box', (-1.0, -1.0, -0.5), (1.0, 1.0, 0.5), pts),
                     configurations=('A', 'B'))
    tmp = Path(tempfile.mkdtemp(prefix='bench_atlas-'))
    print(f'{kernel.status()}; '
          f'{os.cpu_count()} CPUs; load {os.getloadavg()[0]:.2f}')
    try:
        t0 = time.perf_counter()
        r = run_atlas(spec, tmp / 'serial', chunk_size=1)
        serial_s = time.perf_counter() - t0
        serial = read_atlas(tmp / 'serial')
        cell_s = serial_s / r.n_cells
        k = chunk_size_for(cell_s)
        print(f'serial: {r.n_cells} cells in {serial_s:.2f} s = {cell_s * 1e3:.1f} ms/cell, '
              f'{1.0 / cell_s:.2f} cells/s per core; chunk for ~2 s tasks: {k} cells')
        walls, ok = {}, True
        rate = 0.0
        for n in (1, 2):
            c = Cluster(n, tmp / 'dask.log')
            try:
                with DaskExecutor(c.client) as ex:
                    size = chunk_size_for(cell_s, n_cells=r.n_cells, workers=n)
                    t0 = time.perf_counter()
                    run_atlas(spec, tmp / f'dask{n}', ex, chunk_size=size)
                    walls[n] = time.perf_counter() - t0
                    same = same_cells(read_atlas(tmp / f'dask{n}'), serial)
                    ok &= same
                    print(f'dask, {n} worker(s): {walls[n]:.2f} s (chunks of {size}), '
                          f'{r.n_cells / walls[n]:.2f} cells/s; table == serial: {same}')
                    if n == 2:
                        ex.map(_noop, range(8))                 # warm
                        t0 = time.perf_counter()
                        futs = c.client.map(_noop, range(a.empty_tasks), pure=False)
                        c.client.gather(futs)
                        per_task = (time.perf_counter() - t0) / a.empty_tasks
                        rate = 1.0 / per_task
                        print(f'dask cost per task (empty tasks, 2 workers, submit to result):'
                              f' {per_task * 1e3:.2f} ms = {rate:.0f} tasks/s')
            finally:
                c.close()
        print(f'scaling 1 -> 2 workers: {walls[1] / walls[2]:.2f}x '
              f'(2 cores shared with the client and scheduler)')
        eff = walls[1] / walls[2] / 2.0
        task_s = k * cell_s
        over = 1.0 / (1.0 + 1.0 / (rate * task_s))        # dask's cost per task, amortized
        print(f'\nprojection: c = {1.0 / cell_s:.2f} cells/s per core (serial, this machine), '
              f'tasks of k = {k} cells ({task_s:.1f} s), scheduler r = {rate:.0f} tasks/s '
              f'(measured, empty tasks).\n  ideal: P c x {over:.4f} (dask cost per task '
              f'amortized over a task); measured: P c x e, e = {eff:.2f} (the 1 -> 2 worker '
              'efficiency here, on 2 shared cores: a lower bound); both capped at r k cells/s '
              '(the scheduler); a bigger P needs tasks of >= P / r s')
        print(f'{"cores":>6} {"ideal cells/s":>14} {"measured e":>11} {"bound":>10} '
              f'{"2.6e6 cells":>12} {"task >= s":>10}')
        for p in (1, 2, 64, 1000):
            cap = rate * k
            ideal = min(p / cell_s * over, cap)
            meas = min(p / cell_s * (1.0 if p == 1 else eff), cap)
            bound = 'cores' if p / cell_s * over <= cap else 'scheduler'
            print(f'{p:>6} {ideal:>14.1f} {meas:>11.1f} {bound:>10} '
                  f'{2.6e6 / ideal / 3600.0:>10.2f} h {p / rate:>10.2f}')
        return 0 if ok else 1
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == '__main__':
    sys.exit(main())
