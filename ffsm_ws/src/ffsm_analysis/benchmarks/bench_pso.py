"""Maximum-payload initial configuration by PSO (Section 4): the paper's full run, timed.

Run from the package root::

    python benchmarks/bench_pso.py --scenario variant_base_inertia --workers 0
    python benchmarks/bench_pso.py --particles 10 --generations 3        # a quick look
    python benchmarks/bench_pso.py --minimize                            # contrast run (config. B)
    python benchmarks/bench_pso.py --scheduler tcp://host:8786           # dask.distributed
    python benchmarks/bench_pso.py --particles 20 --generations 10 --dt 1 --workers 1 --compare
                                     # exhaustive vs threshold-aware: runs, samples, time, same?

Prints per-generation progress, then the best lambda_max, q_r and q_ini (deg), evaluation counts,
the wall time and the best-per-generation history (Figs. 4-5); ``--json OUT`` writes them too.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
try:
    import ffsm_analysis  # noqa: F401
except ImportError:
    sys.path.insert(0, str(ROOT))

from ffsm_analysis.optimization.initial_configuration import optimize_initial_configuration  # noqa: E402
from ffsm_analysis.scenario.parallel import make_executor, scenario_key  # noqa: E402
from ffsm_analysis.scenario.problem import Problem  # noqa: E402


def _deg(q: np.ndarray | None) -> list[float] | None:
    return None if q is None else [round(float(v), 4) for v in np.degrees(q)]


def _num(v: float) -> float | None:
    return None if not math.isfinite(v) else float(v)


def _compare(problem: Problem, settings: dict, ex: object, minimize: bool) -> int:
    """Exhaustive vs threshold-aware evaluation: runs, samples, time; 1 if the swarms differ.

    Samples are counted by the compiled kernel (``motion.kernel.STATS``) in whichever process
    ran each evaluation and returned with it; 0 where the Python loop ran.
    """
    rows = {}
    for name, prune in (('exhaustive', False), ('threshold-aware', True)):
        r = optimize_initial_configuration(problem, settings, ex, minimize=minimize, prune=prune)
        rows[name] = r
        print(f'{name:>16}: {r.mlcc_evaluations:8d} runs {r.samples:11d} samples '
              f'{r.wall_time:8.2f} s  ({r.pruned} of {r.evaluations} particle evaluations '
              f'pruned)  best lambda_max {r.lambda_best:.6g}', flush=True)
    e, p = rows['exhaustive'], rows['threshold-aware']
    same = (e.fitness_history == p.fitness_history and np.array_equal(e.q_r_best, p.q_r_best)
            and e.lambda_best == p.lambda_best and e.ik_failures == p.ik_failures)
    print(f'{"ratio":>16}: {e.mlcc_evaluations / max(p.mlcc_evaluations, 1):8.2f}x runs '
          f'{e.samples / max(p.samples, 1):7.2f}x samples {e.wall_time / p.wall_time:6.2f}x time'
          f'; history and result bit-identical: {"yes" if same else "NO"}')
    return 0 if same else 1


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, run the swarm, print (and optionally write) the summary."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='paper',
                    help='paper | variant_base_inertia | a scenario YAML path')
    ap.add_argument('--particles', type=int, default=100)
    ap.add_argument('--generations', type=int, default=100)
    ap.add_argument('--seed', type=int, default=None, help='default: the scenario pso.seed')
    ap.add_argument('--workers', type=int, default=0, help='0: all cores, 1: serial')
    ap.add_argument('--minimize', action='store_true', help='contrast run: smallest MLCC')
    ap.add_argument('--scheduler', default='', metavar='ADDRESS',
                    help='dask.distributed scheduler address (overrides --workers)')
    ap.add_argument('--update', choices=('standard', 'paper'), default=None,
                    help='position update: standard x+v_{k+1} or as printed x+v_k')
    ap.add_argument('--dt', type=float, default=None,
                    help='override the control period (s) to cut the cost of one MLCC')
    ap.add_argument('--exhaustive', action='store_true',
                    help='evaluate every particle in full (no threshold-aware pruning)')
    ap.add_argument('--compare', action='store_true',
                    help='run exhaustive and threshold-aware; print runs, samples and time of '
                         'each and whether the swarms agree bit for bit')
    ap.add_argument('--json', default='', metavar='OUT', help='write the summary as JSON')
    a = ap.parse_args(argv)

    settings: dict = {'particles': a.particles, 'generations': a.generations}
    if a.seed is not None:
        settings['seed'] = a.seed
    if a.update:
        settings['update'] = a.update
    overrides = {'dt': a.dt} if a.dt else None
    scenario = scenario_key(a.scenario)

    def progress(gen: int, lam: float, evals: int, elapsed: float) -> None:
        print(f'generation {gen:4d}: best lambda_max {lam:.6g}  evaluations {evals:6d}  '
              f'{elapsed:8.1f} s', flush=True)

    problem = Problem.from_overrides(scenario, overrides)
    with make_executor(a.workers, a.scheduler, scenario=scenario) as ex:
        print(f'{type(ex).__name__} with {ex.workers} worker(s); scenario {scenario}; '
              f'{a.particles} particles x {a.generations} generations', flush=True)
        if a.compare:
            return _compare(problem, settings, ex, a.minimize)
        r = optimize_initial_configuration(problem, settings, ex, progress, minimize=a.minimize,
                                           prune=not a.exhaustive)

    binding = None if r.mlcc is None else r.mlcc.binding.kind_name.upper()
    per_eval = r.wall_time / max(r.evaluations, 1)
    summary = {
        'scenario': r.scenario, 'minimize': r.minimize, 'workers': ex.workers,
        'particles': r.settings.particles, 'generations': r.settings.generations,
        'generations_done': r.generations_done, 'canceled': r.canceled,
        'settings': {k: v for k, v in vars(r.settings).items()},
        'lambda_best': _num(r.lambda_best),
        'payload_mass': None if r.mlcc is None else r.mlcc.payload_mass,
        'binding': binding,
        'q_r_best_deg': _deg(r.q_r_best), 'q_ini_best_deg': _deg(r.q_ini_best),
        'evaluations': r.evaluations, 'mlcc_evaluations': r.mlcc_evaluations,
        'samples': r.samples, 'pruned': r.pruned, 'prune': not a.exhaustive,
        'ik_failures': r.ik_failures, 'cache_hits': r.cache_hits,
        'wall_time_s': r.wall_time, 'wall_per_particle_s': per_eval,
        'history': [_num(h) for h in r.history],
    }
    print(f'best lambda_max   : {r.lambda_best:.6g}'
          + (f'  (m = {r.mlcc.payload_mass:.6g} kg, binding {binding})'
             if r.mlcc is not None else ''))
    print(f'best q_r   (deg)  : {summary["q_r_best_deg"]}')
    print(f'best q_ini (deg)  : {summary["q_ini_best_deg"]}')
    print(f'evaluations       : {r.evaluations} particles ({r.cache_hits} cached), '
          f'{r.mlcc_evaluations} tracking runs, {r.samples} samples, {r.ik_failures} IK '
          f'failures, {r.pruned} pruned ({"exhaustive" if a.exhaustive else "threshold-aware"})')
    print(f'wall time         : {r.wall_time:.2f} s ({per_eval:.3f} s per particle evaluation)')
    print(f'history           : {[round(h, 6) for h in r.history]}')
    if a.json:
        Path(a.json).write_text(json.dumps(summary, indent=2, default=str), encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
