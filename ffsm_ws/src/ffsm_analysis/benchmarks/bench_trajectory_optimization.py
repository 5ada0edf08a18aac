"""Maximum-payload trajectory between two poses: the gain over the straight line (issue #21).

Run from the package root (after ``source ffsm_ws/tools/env.sh``)::

    python benchmarks/bench_trajectory_optimization.py [--budget 600] [--workers 2]
        [--cases variant:B variant:A smallsat:A canadarm2:A] [--figure DIR] [--json FILE]

For each case: the scenario's straight-line task from a named configuration, the duration free
in [T, 1.5 T], CMA-ES with the default settings (K = 2 harmonics, max deviation half the
start-goal distance, seed 1).  Prints the markdown gain table (straight line at the task's
timing, straight line at the optimum's duration, optimized; binding family each), candidates
per second, and the wall time; ``--figure`` draws the paths and the base attitude of one case.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
try:
    import ffsm_analysis  # noqa: F401
except ImportError:
    sys.path.insert(0, str(ROOT))

import ffsm_analysis.optimization.trajectory_optimization as topt  # noqa: E402
from ffsm_analysis.scenario.config import load_scenario  # noqa: E402
from ffsm_analysis.scenario.parallel import make_executor  # noqa: E402
from ffsm_analysis.scenario.problem import Problem  # noqa: E402

SCENARIOS = {'variant': 'variant_base_inertia', 'smallsat': 'smallsat_6dof',
             'canadarm2': 'canadarm2_iss', 'paper': 'paper'}


def run_case(key: str, config: str, budget: int, workers: int, seed: int
             ) -> tuple[str, topt.TrajectoryOptimizationResult, object]:
    name = SCENARIOS.get(key, key)
    sc = load_scenario(name)
    q = sc.configuration(config)
    task = sc.task(q)
    space = topt.space_for_task(sc.system, task, 1.5 * task.total_time)
    fields = {f: getattr(task, f) for f in task.__dataclass_fields__ if f != 'q_ini'}
    problem = Problem(name, fields, None, sc.payload, sc.limits, sc.search)
    settings = topt.TrajectorySearch(budget=budget, seed=seed)
    with make_executor(workers, scenario=name) as ex:
        res = topt.optimize_trajectory(problem, q, space, sc.payload, sc.search, settings, ex)
    return f'{name} {config}', res, (sc, task)


def figure(path: Path, label: str, res: topt.TrajectoryOptimizationResult, sc, task) -> None:
    import dataclasses

    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from ffsm_analysis.motion.tracking import TrajectoryTracker

    lam = res.straight_same_duration.lambda_max
    line_task = dataclasses.replace(task, total_time=res.duration,
                                    accel_time=task.accel_time * res.duration / task.total_time,
                                    decel_time=task.decel_time * res.duration / task.total_time)
    runs = {'straight line': TrajectoryTracker(sc.system, line_task, sc.limits),
            'optimized': TrajectoryTracker(sc.system, dataclasses.replace(
                task, ee_trajectory=res.trajectory), sc.limits)}
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    limit = np.asarray(sc.limits.base_attitude_max, dtype=float)
    for (name, tr), color in zip(runs.items(), ('tab:gray', 'tab:blue'), strict=True):
        r = tr.simulate(sc.payload, lam, early_exit=False)
        p = tr.path.position
        ax[0].plot(p[:, 0], p[:, 1], color=color, label=name)
        ax[1].plot(p[:, 0], p[:, 2], color=color, label=name)
        ax[2].plot(r.times, (np.abs(r.base_euler) / limit).max(axis=1), color=color,
                   label=name)
    ax[0].set(xlabel='x [m]', ylabel='y [m]', title='EE path, top view')
    ax[1].set(xlabel='x [m]', ylabel='z [m]', title='EE path, side view')
    ax[2].axhline(1.0, color='tab:red', ls='--', label='limit')
    ax[2].set(xlabel='t [s]', ylabel='max_i |Euler_i| / limit_i',
              title=f'base attitude at lambda {lam:.4f}')
    for a in ax:
        a.legend(fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(f'{label}: straight line lambda_max {res.straight_same_duration.lambda_max:.4f}'
                 f' vs optimized path {res.mlcc.lambda_max:.4f} ({res.duration:.1f} s)')
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def duration_figure(path: Path) -> None:
    """lambda_max and each family's limit vs the duration, variant B's straight line."""
    from ffsm_analysis.capacity.duration import capacity_vs_duration
    from ffsm_analysis.study.figures import plot_capacity_vs_duration

    sc = load_scenario('variant_base_inertia')
    task = sc.task(sc.configuration('B'))
    points = capacity_vs_duration(sc.system, task, sc.limits, sc.payload,
                                  np.arange(55.0, 165.0, 5.0), sc.search)
    plot_capacity_vs_duration(points, path, 'variant B, straight line: payload vs duration')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--budget', type=int, default=600)
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--cases', nargs='+',
                    default=['variant:B', 'variant:A', 'smallsat:A', 'canadarm2:A'])
    ap.add_argument('--figure', type=Path, default=None, help='folder for the figure of case 1')
    ap.add_argument('--json', type=Path, default=None)
    args = ap.parse_args()
    rows, data = [], []
    for i, case in enumerate(args.cases):
        key, config = case.split(':')
        t0 = time.perf_counter()
        label, res, (sc, task) = run_case(key, config, args.budget, args.workers, args.seed)
        wall = time.perf_counter() - t0
        rows.append((label, res))
        print(f'{label}: {res.mlcc.summary(sc.system.joint_names)}; straight '
              f'{res.straight.lambda_max:.4f}; {res.evaluations} candidates in {wall:.1f} s '
              f'({res.evaluations / res.wall_time:.2f} per s, {args.workers} workers)',
              flush=True)
        data.append({'case': label, 'straight': res.straight.lambda_max,
                     'straight_same_duration': res.straight_same_duration.lambda_max,
                     'optimized': res.mlcc.lambda_max, 'duration': res.duration,
                     'binding_straight': res.straight.binding.kind.name.lower(),
                     'binding_optimized': res.mlcc.binding.kind.name.lower(),
                     'x_best': [float(v) for v in res.x_best], 'wall_s': wall,
                     'candidates': res.evaluations})
        if args.figure is not None and i == 0:
            figure(args.figure / 'trajectory_optimization.png', label, res, sc, task)
            duration_figure(args.figure / 'capacity_vs_duration.png')
    print()
    print(topt.gain_table(rows))
    if args.json:
        args.json.write_text(json.dumps(data, indent=1))


if __name__ == '__main__':
    main()
