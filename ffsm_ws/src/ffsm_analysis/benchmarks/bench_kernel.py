"""Compiled motion kernel (issue #13) versus the Python loop and the reference, side by side.

Run from the package root (or ``make bench BENCH=bench_kernel``)::

    python benchmarks/bench_kernel.py                        # sections 1-3 (about 2 min)
    python benchmarks/bench_kernel.py --pso 100 100 --workers 1 2 --dask 2   # + full PSO
    python benchmarks/bench_kernel.py --memory 100000        # + peak RSS of a 100 000-sample task

1. MLCC per configuration: compiled kernel, Python loop (``FFSM_KERNEL=python``) and the reference
   loop (:mod:`ffsm_analysis.capacity.reference`), ratios against the reference, identical
   lambda_max.
2. Per step of one complete 801-sample run: the kernel alone (no constraint family), the kernel
   with its checks through ``simulate``, the Python loop, and the plain Pinocchio call sequence
   from Python (crba, frame Jacobian, nonLinearEffects, integrate; no linear algebra, no checks).
3. PSO particle (IK + MLCC of one seed, serial) against one reference evaluation (one complete
   reference run), kernel and Python loop.
4. (``--pso P G``) full PSO wall time and per particle for each ``--workers`` count (1: serial,
   else a process pool) and each ``--dask`` LocalCluster size, scaling, peak RSS.
5. (``--memory K``) peak RSS of one K-sample run and of its MLCC, in a fresh process each.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import resource
import subprocess
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
try:
    import ffsm_analysis  # noqa: F401
except ImportError:
    sys.path.insert(0, str(ROOT))

import pinocchio as pin  # noqa: E402

from ffsm_analysis.capacity.mlcc import evaluate_mlcc  # noqa: E402
from ffsm_analysis.capacity.reference import reference_mlcc, reference_run  # noqa: E402
from ffsm_analysis.model.free_floating import LWA  # noqa: E402
from ffsm_analysis.motion import kernel  # noqa: E402
from ffsm_analysis.motion.tracking import TrajectoryTracker  # noqa: E402
from ffsm_analysis.scenario.config import load_scenario  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_mlcc import median_time as timed  # noqa: E402  (the same median timer)


def with_kernel(which: str, fn, *args, **kw):
    """``fn(*args, **kw)`` with ``FFSM_KERNEL=which``."""
    old = os.environ.get('FFSM_KERNEL')
    os.environ['FFSM_KERNEL'] = which
    try:
        return fn(*args, **kw)
    finally:
        if old is None:
            del os.environ['FFSM_KERNEL']
        else:
            os.environ['FFSM_KERNEL'] = old


def section_mlcc(scenarios, repeat: int) -> bool:
    print('\n1. MLCC per configuration [s] (median of', repeat, '; reference: one run)')
    print(f'{"scenario":<22}{"conf":<5}{"kernel":>9}{"python":>9}{"reference":>11}'
          f'{"ref/kernel":>12}{"ref/python":>12}{"kernel x":>10}{"evals":>7}{"lambda_max":>12}'
          f'{"same":>6}{"samples":>9}{"runs":>6}{"floor":>7}')
    ok = True
    for name, sc in scenarios.items():
        for conf in ('A', 'B'):
            tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(conf)), sc.limits)
            run = lambda tr=tr, sc=sc: evaluate_mlcc(tr, sc.payload, sc.search)  # noqa: E731
            before = dict(kernel.STATS)
            t_k, r_k = with_kernel('compiled', timed, run, repeat)
            samples = (kernel.STATS['samples'] - before['samples']) / repeat
            calls = (kernel.STATS['kernel_calls'] - before['kernel_calls']) / repeat
            t_p, r_p = with_kernel('python', timed, run, repeat)
            t_r, lam_r = timed(lambda tr=tr, sc=sc: reference_mlcc(tr, sc.payload, sc.search), 1)
            same = r_k.lambda_max == r_p.lambda_max == lam_r
            ok &= same
            # floor: reference time / (samples simulated x the kernel's cost per step alone),
            # the ratio if the per-run Python overhead (result, search) were free.
            step = kernel_step_cost(sc, tr) if kernel.available() else float('nan')
            print(f'{name:<22}{conf:<5}{t_k:>9.4f}{t_p:>9.4f}{t_r:>11.2f}{t_r / t_k:>12.1f}'
                  f'{t_r / t_p:>12.1f}{t_p / t_k:>10.2f}{r_k.evaluations:>7d}'
                  f'{r_k.lambda_max:>12.6g}{"yes" if same else "NO":>6}{samples:>9.0f}'
                  f'{calls:>6.0f}{t_r / (samples * step):>7.0f}')
    print('   samples / runs: samples the kernel computes and kernel runs per MLCC; floor: '
          'ref / (samples x kernel cost per step)')
    return ok


def bare_track(sc, tr):
    """A callable: one complete kernel run with no constraint family, on fresh arrays.

    Motion, torques and attitudes only, no checks.
    """
    from ffsm_kernel import _ffsm_kernel as ext

    sysm = sc.system
    sysm.set_payload(sc.payload, 0.1)
    k, nq, n = tr.path.samples, sysm.model.nq, sysm.n
    mot = ext.Motion(sysm.model, sysm.ee_id)
    none = ext.Checks([], np.r_[0.0, 0.0, 0.0, 1.0])

    def once():
        bufs = (np.zeros((k, nq)), np.zeros((k, n + 6)), np.zeros((k, n)), np.zeros((k, n)),
                np.zeros((k, 3)))
        return mot.track(tr.path.velocity, tr.task.dt, False, none, tr.q0.copy(), *bufs)
    return once


def kernel_step_cost(sc, tr) -> float:
    """Seconds per sample of the kernel alone (a complete run at lambda = 0.1, no checks)."""
    t, _ = timed(bare_track(sc, tr), 5)
    return t / tr.path.samples


def section_step(sc, repeat: int) -> None:
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('A')), sc.limits)
    k = tr.path.samples
    sysm = sc.system
    sysm.set_payload(sc.payload, 0.1)
    model, data = sysm.model, sysm.data
    print(f'\n2. Per step of one complete {k}-sample run [us] (variant A, lambda = 0.1, '
          f'median of {repeat})')
    rows = []
    if kernel.available():
        rows.append(('kernel alone (C++ call, no constraint family)',
                     timed(bare_track(sc, tr), repeat)[0]))
        rows.append(('kernel with its checks (simulate, the product path)', with_kernel(
            'compiled', timed, lambda: tr.simulate(sc.payload, 0.1, early_exit=False),
            repeat)[0]))
    rows.append(('Python loop (simulate, FFSM_KERNEL=python)', with_kernel(
        'python', timed, lambda: tr.simulate(sc.payload, 0.1, early_exit=False), repeat)[0]))
    res = with_kernel('python', tr.simulate, sc.payload, 0.1, early_exit=False)
    qs = np.c_[res.base, res.q]
    vs = np.c_[res.base_twist_local, res.qdot]
    ee = sysm.ee_id

    def plain():
        for i in range(k):
            pin.crba(model, data, qs[i])
            pin.computeFrameJacobian(model, data, qs[i], ee, LWA)
            pin.nonLinearEffects(model, data, qs[i], vs[i])
            pin.integrate(model, qs[i], vs[i] * 0.1)

    rows.append(('plain Pinocchio calls from Python (crba, J, nle, integrate)',
                 timed(plain, repeat)[0]))
    t_ref, _ = timed(lambda: reference_run(tr, sc.payload, 0.1), 1)
    rows.append(('reference loop (pinv, class methods)', t_ref))
    base = rows[0][1]
    plain_t = [t for n, t in rows if n.startswith('plain')][0]
    print(f'{"":<62}{"us/step":>9}{"run [ms]":>10}{"x kernel":>10}{"/ plain":>9}')
    for name, t in rows:
        print(f'{name:<62}{1e6 * t / k:>9.2f}{1e3 * t:>10.2f}{t / base:>10.2f}'
              f'{t / plain_t:>9.2f}')


def section_particle(name: str, seeds: int) -> None:
    from ffsm_analysis.optimization.initial_configuration import SeedFitness
    from ffsm_analysis.scenario.parallel import cached_scenario

    sc = cached_scenario(name)
    rng = np.random.default_rng(7)
    qs = [rng.uniform(sc.system.q_min, sc.system.q_max) for _ in range(seeds)]
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('A')), sc.limits)
    t_ref, _ = timed(lambda: reference_run(tr, sc.payload, 0.1), 3)
    print(f'\n3. PSO particle (IK + MLCC of one seed, serial, {seeds} random seeds, {name}) '
          f'vs one reference evaluation ({1e3 * t_ref:.1f} ms)')
    out = {}
    for which in ('compiled', 'python'):
        if which == 'compiled' and not kernel.available():
            continue
        fit = SeedFitness(name)
        with_kernel(which, fit, qs[0])
        t0 = time.perf_counter()
        evs = [with_kernel(which, fit, q) for q in qs]
        t = (time.perf_counter() - t0) / seeds
        out[which] = [e.lambda_max for e in evs]
        runs = sum(e.mlcc_evaluations for e in evs) / seeds
        print(f'  {which:<9} {1e3 * t:8.1f} ms per particle = {t / t_ref:5.3f} reference '
              f'evaluations ({runs:.1f} tracking runs per particle)')
    if len(out) == 2:
        print('  same lambda_max for every seed:', 'yes' if out['compiled'] == out['python']
              else 'NO')


def section_pso(name: str, particles: int, generations: int, workers: list[int],
                dask_workers: list[int]) -> None:
    """Full PSO: serial or process pools (``workers``), then dask LocalClusters."""
    from ffsm_analysis.optimization.initial_configuration import optimize_initial_configuration
    from ffsm_analysis.scenario.parallel import DaskExecutor, make_executor, scenario_key

    print(f'\n4. Full PSO {particles} x {generations}, {name}, kernel: {kernel.status()}')
    base = None

    def cpu() -> float:
        usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                     resource.RUSAGE_CHILDREN)]
        return sum(u.ru_utime + u.ru_stime for u in usage)

    def executors():
        for w in workers:
            yield (f'{"serial" if w == 1 else "processes"} {w}',
                   lambda w=w: make_executor(w, '', scenario=scenario_key(name)), None)
        for w in dask_workers:
            from distributed import Client, LocalCluster

            cluster = LocalCluster(n_workers=w, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
            yield f'dask LocalCluster {w}', lambda client=client: DaskExecutor(client), cluster

    for label, make, cluster in executors():
        c0 = cpu()
        t0 = time.perf_counter()
        with make() as ex:
            r = optimize_initial_configuration(scenario_key(name),
                                               {'particles': particles,
                                                'generations': generations}, ex)
        wall = time.perf_counter() - t0
        cpu_s = cpu() - c0          # dask workers are not children of this process: master only
        if cluster is not None:
            cluster.close()
        peak_children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        peak_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        base = base or wall
        load = os.getloadavg()[0]
        print(f'  {label:<20}: wall {wall:8.1f} s, {wall / r.evaluations:.4f} s per '
              f'particle, scaling x{base / wall:.2f}, best lambda_max {r.lambda_best:.6g}, '
              f'{r.mlcc_evaluations} tracking runs; CPU {cpu_s / r.evaluations:.4f} s per '
              f'particle (this process and its children), load average {load:.1f} on '
              f'{os.cpu_count()} CPUs; peak RSS master {peak_self:.0f} MB, largest child '
              f'{peak_children:.0f} MB')


MEMORY_CHILD = r'''
import sys, time
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
def rss():
    with open('/proc/self/status') as f:
        d = dict(line.split(':', 1) for line in f)
    return int(d['VmRSS'].split()[0]) / 1024, int(d['VmHWM'].split()[0]) / 1024
k, what = int(sys.argv[1]), sys.argv[2]
sc = load_scenario('variant_base_inertia')
tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('B'), dt=80.0 / (k - 1)), sc.limits)
t0 = time.perf_counter()
r = (tr.simulate(sc.payload, 0.3, early_exit=False) if what == 'run'
     else evaluate_mlcc(tr, sc.payload, sc.search))
t = time.perf_counter() - t0
held, peak = rss()
del r
import gc; gc.collect()
after = rss()[0]
print(f'{t:.2f} {peak:.0f} {held:.0f} {after:.0f}')
'''


def section_memory(samples: int) -> None:
    print(f'\n5. Memory of a {samples}-sample task (variant B; fresh process each; MB)')
    for which in ('compiled', 'python'):
        for what in ('run', 'mlcc'):
            env = dict(os.environ, FFSM_KERNEL=which)
            out = subprocess.run([sys.executable, '-c', MEMORY_CHILD, str(samples), what],
                                 env=env, capture_output=True, text=True, check=True).stdout
            t, peak, held, after = out.split()
            print(f'  {which:<9}{what:<5} {float(t):8.2f} s  peak RSS {peak:>6}  with result '
                  f'{held:>6}  after releasing it {after:>6}')


def main(argv: list[str] | None = None) -> int:
    """Print the sections."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=5)
    ap.add_argument('--seeds', type=int, default=40, help='section 3: random seeds')
    ap.add_argument('--pso', type=int, nargs=2, metavar=('PARTICLES', 'GENERATIONS'))
    ap.add_argument('--workers', type=int, nargs='+', default=[2],
                    help='section 4: process counts (1: serial)')
    ap.add_argument('--dask', type=int, nargs='*', default=[], metavar='WORKERS',
                    help='section 4: also dask LocalClusters of these worker counts')
    ap.add_argument('--pso-scenario', default='paper')
    ap.add_argument('--memory', type=int, default=0, metavar='SAMPLES')
    ap.add_argument('--skip', nargs='*', default=[], choices=('mlcc', 'step', 'particle'))
    a = ap.parse_args(argv)
    print(kernel.status(), f'| {os.cpu_count()} CPUs')
    ok = True
    scenarios = {n: load_scenario(n) for n in ('paper', 'variant_base_inertia')}
    if 'mlcc' not in a.skip:
        ok = section_mlcc(scenarios, a.repeat)
    if 'step' not in a.skip:
        section_step(scenarios['variant_base_inertia'], a.repeat)
    if 'particle' not in a.skip:
        section_particle(a.pso_scenario, a.seeds)
    if a.pso:
        section_pso(a.pso_scenario, a.pso[0], a.pso[1], a.workers, a.dask)
    if a.memory:
        section_memory(a.memory)
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
