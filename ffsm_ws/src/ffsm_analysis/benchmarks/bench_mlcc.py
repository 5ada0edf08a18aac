"""MLCC benchmark: time per lambda evaluation and per MLCC, fast loop versus reference loop.

Run from the package root (or ``make bench BENCH=bench_mlcc``)::

    python benchmarks/bench_mlcc.py [--scenario paper variant_base_inertia] [--repeat 5]

The reference is :mod:`ffsm_analysis.capacity.reference`: ``np.linalg.pinv`` per step, the
class-level
Jacobian and inverse dynamics, no early exit.  Both must give the same lambda_max.  The fast loop
is the compiled kernel when it is built (``FFSM_KERNEL=python`` for the Python loop);
``bench_kernel.py`` shows both side by side.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import statistics
import sys
import time

try:
    import ffsm_analysis  # noqa: F401
except ImportError:  # running from the source tree without the workspace sourced
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.mlcc import evaluate_mlcc  # noqa: E402
from ffsm_analysis.capacity.reference import reference_mlcc, reference_run  # noqa: E402
from ffsm_analysis.motion.tracking import TrajectoryTracker  # noqa: E402
from ffsm_analysis.scenario.config import load_scenario  # noqa: E402


def median_time(fn, repeat: int) -> tuple[float, object]:
    """Median wall time of ``fn()`` over ``repeat`` runs, and its last result."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', nargs='+', default=['paper', 'variant_base_inertia'])
    ap.add_argument('--repeat', type=int, default=5)
    args = ap.parse_args(argv)
    print(f'{"scenario":<22}{"conf":<5}{"eval full [ms]":>15}{"ref eval [ms]":>14}'
          f'{"MLCC [s]":>10}{"evals":>7}{"ref MLCC [s]":>13}{"speed-up":>9}'
          f'{"lam_max":>10}{"ref lam":>10}')
    ok = True
    for name in args.scenario:
        sc = load_scenario(name)
        for conf in ('A', 'B'):
            tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(conf)), sc.limits)
            t_eval, _ = median_time(lambda tr=tr, sc=sc: tr.simulate(sc.payload, 0.1,
                                                                     early_exit=False),
                                    args.repeat)
            t_ref_eval, _ = median_time(lambda tr=tr, sc=sc: reference_run(tr, sc.payload, 0.1),
                                        1)
            t_mlcc, res = median_time(lambda tr=tr, sc=sc: evaluate_mlcc(tr, sc.payload,
                                                                         sc.search),
                                      args.repeat)
            t_ref, lam_ref = median_time(lambda tr=tr, sc=sc: reference_mlcc(tr, sc.payload,
                                                                             sc.search), 1)
            ok &= lam_ref == res.lambda_max
            print(f'{name:<22}{conf:<5}{t_eval * 1e3:>15.1f}{t_ref_eval * 1e3:>14.1f}'
                  f'{t_mlcc:>10.3f}{res.evaluations:>7d}{t_ref:>13.2f}{t_ref / t_mlcc:>9.1f}'
                  f'{res.lambda_max:>10.5f}{lam_ref:>10.5f}')
    print('identical lambda_max:', 'yes' if ok else 'NO')
    print('(eval full = one complete 801-sample run at lambda = 0.1, tracking error not computed; '
          'MLCC = median of', args.repeat, 'runs)')
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
