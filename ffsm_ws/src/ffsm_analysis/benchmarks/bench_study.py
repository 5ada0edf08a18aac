"""Load-carrying capacity analysis benchmark: constraint curves and configuration sweeps.

Run from the package root (or ``make bench BENCH=bench_study``)::

    python benchmarks/bench_study.py [--configurations 20] [--lambda-points 51]
                                     [--scenario variant_base_inertia] [--seed 1] [--dt DT]

Times the constraint curves (Figs. 10-11, one full run per lambda) of configurations A and B,
then a sweep of N random configurations serially and on all cores (a process pool), checks that
both sweeps agree and prints the attainable lambda_max ranges and the allowable payload range.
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

import numpy as np  # noqa: E402

from ffsm_analysis.scenario.config import load_scenario  # noqa: E402
from ffsm_analysis.scenario.parallel import ProcessExecutor, scenario_key  # noqa: E402
from ffsm_analysis.scenario.problem import Problem  # noqa: E402
from ffsm_analysis.study.curves import constraint_curves, lambda_grid  # noqa: E402
from ffsm_analysis.study.intervals import format_intervals  # noqa: E402
from ffsm_analysis.study.sweeps import configuration_sweep  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table; exit status 1 if serial and parallel sweeps differ."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--configurations', type=int, default=20, help='N of the sweep')
    ap.add_argument('--lambda-points', type=int, default=51)
    ap.add_argument('--scenario', default='variant_base_inertia')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--dt', type=float, default=None, help='control period override [s]')
    ap.add_argument('--workers', type=int, default=0, help='parallel workers (0: all cores)')
    a = ap.parse_args(argv)
    if a.configurations < 1 or a.lambda_points < 2 or a.workers < 0:
        ap.error('--configurations >= 1, --lambda-points >= 2 and --workers >= 0 required')
    ov = {'dt': a.dt} if a.dt else {}
    lam = lambda_grid(a.lambda_points)
    key = scenario_key(a.scenario)
    sc = load_scenario(a.scenario)
    problem = Problem.from_overrides(key, ov)
    print(f'scenario {sc.name}, {lam.size} lambda points, dt '
          f'{ov.get("dt", sc.task_defaults.get("control_period", 0.1))} s, '
          f'{os.cpu_count()} cores')
    for conf in ('A', 'B'):
        t0 = time.perf_counter()
        c = constraint_curves(Problem.from_overrides(sc, ov), conf, lam)
        t = time.perf_counter() - t0
        print(f'curves {conf}: {t:6.2f} s ({t / lam.size * 1e3:5.1f} ms per point); feasible '
              f'{format_intervals(c.intervals)}; statuses '
              f'{ {s: c.status.count(s) for s in ("ok", "infeasible", "singular")} }')
    results = {}
    workers = a.workers or os.cpu_count() or 1
    for label in ('serial', f'{workers} workers'):
        t0 = time.perf_counter()
        if label == 'serial':
            r = configuration_sweep(problem, a.configurations, a.seed, lam)
        else:
            with ProcessExecutor(workers, scenario=key) as ex:
                r = configuration_sweep(problem, a.configurations, a.seed, lam, ex)
        t = time.perf_counter() - t0
        results[label] = r
        print(f'sweep {a.configurations} configurations, {label:<10}: {t:7.2f} s '
              f'({t / a.configurations:5.2f} s per configuration, pool start included)')
    r, p = results.values()
    same = (r.attainable == p.attainable and r.allowable == p.allowable
            and np.array_equal(r.lambda_max, p.lambda_max))
    lm = r.lambda_max
    print(f'speed-up {results["serial"].wall_time / p.wall_time:.2f}x; serial == parallel: '
          f'{same}')
    print(f'solved {len(r.configurations)}, IK failures {r.ik_failures}, incompetent '
          f'{r.incompetent}; lambda_max min {lm.min():.4f} median {np.median(lm):.4f} '
          f'max {lm.max():.4f}' if lm.size else 'no configuration solved')
    print(f'attainable lambda_max (gap {r.cluster_gap}): {format_intervals(r.attainable)}')
    print(f'allowable payload range: {format_intervals(r.allowable)}')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
