"""The backend boundary's cost on the hot path (issue #23): MLCC, one run, a fresh tracker.

Run from the package root::

    python benchmarks/bench_backend.py [--repeat 15]

Prints, per scenario and configuration, the *minimum* wall time over ``--repeat`` runs (the
minimum, not the median: on a shared machine the load only adds time) of

* ``mlcc``: :func:`~ffsm_analysis.capacity.mlcc.evaluate_mlcc` of one tracker (the MLCC hot path,
~40-60
  early-exit runs);
* ``run``: one complete 801-sample run at lambda = 0.1 (``simulate``, early exit off);
* ``exit``: one early-exit run at lambda = 0.1 (where the per-run Python around a backend,
  spec, decision and result, weighs most);
* ``fresh``: building a tracker and its first early-exit run (a PSO particle's per-tracker cost:
  the run workspace, the kernel's motion and checks);

for the compiled kernel (``FFSM_KERNEL=auto``) and the Python loop (``FFSM_KERNEL=python``).
Only public API is used, so the same script times an older checkout (``PYTHONPATH``) too.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time

try:
    import ffsm_analysis  # noqa: F401
except ImportError:  # running from the source tree without the workspace sourced
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.mlcc import evaluate_mlcc  # noqa: E402
from ffsm_analysis.motion import kernel  # noqa: E402
from ffsm_analysis.motion.tracking import TrajectoryTracker  # noqa: E402
from ffsm_analysis.scenario.config import load_scenario  # noqa: E402


def best_time(fn, repeat: int) -> float:
    """Minimum wall time of ``fn()`` over ``repeat`` calls (s)."""
    best = float('inf')
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def row(sc, conf: str, repeat: int) -> tuple[float, float, float, float, float]:
    """(mlcc, run, early-exit run, fresh) minimum times in s and lambda_max, current backend."""
    task = sc.task(sc.configuration(conf))
    tr = TrajectoryTracker(sc.system, task, sc.limits)
    lam = evaluate_mlcc(tr, sc.payload, sc.search).lambda_max
    t_mlcc = best_time(lambda: evaluate_mlcc(tr, sc.payload, sc.search), repeat)
    t_run = best_time(lambda: tr.simulate(sc.payload, 0.1, early_exit=False), repeat)
    t_exit = best_time(lambda: tr.simulate(sc.payload, 0.1), 10 * repeat)
    t_fresh = best_time(
        lambda: TrajectoryTracker(sc.system, task, sc.limits).simulate(sc.payload, 0.1), repeat)
    return t_mlcc, t_run, t_exit, t_fresh, lam


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=15)
    a = ap.parse_args(argv)
    print(kernel.status(), f'| {os.cpu_count()} CPUs | {Path(ffsm_analysis.__file__).parent}')
    print(f'{"scenario":22s} conf  backend   mlcc [ms]  run [ms]  exit [us]  fresh [us]  '
          'lambda_max')
    for name in ('paper', 'variant_base_inertia'):
        sc = load_scenario(name)
        for conf in ('A', 'B'):
            for which in ('auto', 'python'):
                os.environ['FFSM_KERNEL'] = which
                reps = a.repeat if which == 'auto' else max(3, a.repeat // 5)
                t_mlcc, t_run, t_exit, t_fresh, lam = row(sc, conf, reps)
                print(f'{name:22s} {conf:4s}  {which:8s} {1e3 * t_mlcc:10.2f} '
                      f'{1e3 * t_run:9.2f} {1e6 * t_exit:10.0f} {1e6 * t_fresh:11.0f}  {lam:.5f}')
    os.environ.pop('FFSM_KERNEL', None)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
