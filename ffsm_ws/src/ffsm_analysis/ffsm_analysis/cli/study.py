"""Load-carrying capacity analysis of a task (paper Section 5.3, Figures 4-5 and 10-13).

* :func:`constraint_curves`: for each payload coefficient lambda one full tracking run
  (Section 3.1, no early exit): peak base attitude phi_b_max, peak torque tau_max, peak joint rate,
  joint-angle margin, feasibility (Eqs. 17-19), the first violated constraint and the feasible
  lambda intervals (Figures 10-11);
* :func:`configuration_sweep`: N random IK seeds q_r -> q_ini (Eqs. 22-23) -> MLCC (Fig. 2) and
  constraint curves per configuration; the attainable lambda_max ranges (a union of intervals)
  and the allowable payload range of the task (union of the feasible sets), in parallel through
  an :class:`~ffsm_analysis.scenario.parallel.Executor`;
* :func:`inertia_sensitivity`: payload mass fixed at lambda m_load, inertia scaled by k
  (Figures 12-13);
* figures (headless matplotlib), JSON/CSV writers and the ``ffsm_study`` command line.

This module is the ``ffsm_study`` command line; the analysis lives in :mod:`.curves`,
:mod:`.sweeps`, :mod:`.results_io` and :mod:`.figures`.

Runs whose peaks are not physical answers are labelled instead of reported: every point has a
``status`` in :data:`STATUSES`.  ``'singular'`` means a SINGULARITY violation (J* or H_b lost
rank), non-finite values, joint rates above ``rate_factor`` times their limit or torques above
``torque_factor`` times their limit (the generalized Jacobian is near-singular and the motion is
numerically meaningless); such points carry NaN values (the measured ones stay in ``raw``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import math
from pathlib import Path
import sys
from typing import Any

import numpy as np

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.scenario.parallel import (
    make_executor,
)
from ffsm_analysis.scenario.problem import Problem, ProblemError, TaskSpec
from ffsm_analysis.study.curves import (
    DEFAULT_COEFFICIENTS,
    ConstraintCurves,
    SensitivityResult,
    curves_of_tracker,
    inertia_sensitivity,
    lambda_grid,
)
from ffsm_analysis.study.figures import plot_constraint_curves, plot_inertia_sensitivity
from ffsm_analysis.study.intervals import (
    format_intervals,
)
from ffsm_analysis.study.results_io import write_curves_csv, write_json, write_sweep_outputs
from ffsm_analysis.study.sweeps import configuration_sweep


# --- command line ----------------------------------------------------------------------------
class TextProgress:
    """``[#####.....]  12/40  3.2 s`` on stderr, redrawn in place."""

    def __init__(self, stream: Any = None, width: int = 30) -> None:
        self.stream = stream or sys.stderr
        self.width = width

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        fill = int(round(self.width * done / max(total, 1)))
        eta = elapsed / done * (total - done) if done else math.nan
        self.stream.write(f'\r[{"#" * fill}{"." * (self.width - fill)}] {done:>5}/{total} '
                          f'{elapsed:7.1f} s  eta {eta:6.1f} s')
        if done >= total:
            self.stream.write('\n')
        self.stream.flush()


def _int_arg(minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from exc
        if v < minimum:
            raise argparse.ArgumentTypeError(f'must be >= {minimum}, got {v}')
        return v
    return parse


def _float_arg(lo: float, hi: float, open_lo: bool = False) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from exc
        if not (math.isfinite(v) and (v > lo if open_lo else v >= lo) and v <= hi):
            raise argparse.ArgumentTypeError(f'must be in {"(" if open_lo else "["}{lo}, {hi}]'
                                             f', got {text}')
        return v
    return parse


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``ffsm_study``."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--scenario', default='variant_base_inertia',
                        help='scenario name or YAML path (default: %(default)s)')
    common.add_argument('--lambda-points', type=_int_arg(2), default=51,
                        help='lambda grid points on [0, 1] (default: %(default)s)')
    common.add_argument('--output', default='ffsm_study_output',
                        help='folder for PNG/JSON/CSV (default: %(default)s)')
    common.add_argument('--dt', type=_float_arg(0.0, 10.0, open_lo=True), default=None,
                        help='control period override [s] (default: the scenario)')
    common.add_argument('--quiet', action='store_true', help='no progress bar')
    ap = argparse.ArgumentParser(prog='ffsm_study', description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='command', required=True)
    c = sub.add_parser('curves', parents=[common], help='constraint curves (Figs. 10-11)')
    c.add_argument('--configuration', nargs='+', default=['A', 'B'],
                   help='named configurations (default: A B)')
    s = sub.add_parser('sweep', parents=[common], help='random initial configurations')
    s.add_argument('--configurations', type=_int_arg(1), default=400)
    s.add_argument('--seed', type=_int_arg(0), default=1)
    s.add_argument('--workers', type=_int_arg(0), default=0, help='0: all cores, 1: serial')
    s.add_argument('--scheduler', default='', help='dask scheduler address (tcp://host:8786)')
    s.add_argument('--cluster-gap', type=_float_arg(0.0, 1.0), default=0.02,
                   help='largest gap inside one attainable lambda_max range')
    i = sub.add_parser('inertia', parents=[common], help='inertia sensitivity (Figs. 12-13)')
    i.add_argument('--configuration', nargs='+', default=['A', 'B'])
    i.add_argument('--lambda', dest='lam', type=_float_arg(0.0, 1.0), default=None,
                   help='payload coefficient (default: the MLCC of each configuration)')
    i.add_argument('--coefficients', type=_float_arg(0.0, 100.0), nargs='+',
                   default=list(DEFAULT_COEFFICIENTS), help='inertia scales k')
    return ap


def _named(sc: Any, names: Sequence[str], ap: argparse.ArgumentParser) -> None:
    unknown = [n for n in names if n not in sc.named_configurations]
    if unknown:
        ap.error(f'--configuration: unknown {unknown[0]!r}; known: '
                 f'{sorted(sc.named_configurations)}')


def _cmd_curves(a: argparse.Namespace, problem: Problem, out: Path,
                ap: argparse.ArgumentParser) -> None:
    sc = problem.scenario()
    _named(sc, a.configuration, ap)
    payload, _, search = problem.resolved()
    lam = lambda_grid(a.lambda_points)
    curves: dict[str, ConstraintCurves] = {}
    summary: dict[str, dict[str, Any]] = {}
    for name in a.configuration:
        tracker = problem.tracker(sc.configuration(name))
        m = evaluate_mlcc(tracker, payload, search)
        c = curves_of_tracker(tracker, payload, lam)
        curves[name] = c
        summary[name] = {'lambda_max': m.lambda_max, 'competent': m.competent,
                         'binding': m.binding.kind_name, 'intervals': c.intervals,
                         'singular_points': c.status.count('singular')}
        print(f'{name}: lambda_max {m.lambda_max:.4f} ({m.binding.kind_name}), '
              f'feasible {format_intervals(c.intervals)}, '
              f'{c.status.count("singular")} singular of {lam.size} points')
    files = plot_constraint_curves(curves, out, 'curves')
    write_curves_csv(curves, out / 'curves.csv')
    write_json({'scenario': sc.name, 'task_overrides': problem.overrides(), 'summary': summary,
                'curves': curves}, out / 'curves.json')
    print('wrote', ', '.join(str(f) for f in files), out / 'curves.csv', out / 'curves.json')


def _cmd_sweep(a: argparse.Namespace, problem: Problem, out: Path) -> None:
    lam = lambda_grid(a.lambda_points)
    with make_executor(a.workers, a.scheduler, scenario=problem.source) as ex:
        print(f'{type(ex).__name__} with {ex.workers} worker(s); {a.configurations} '
              f'configurations, seed {a.seed}, {lam.size} lambda points', file=sys.stderr)
        r = configuration_sweep(problem, a.configurations, a.seed, lam, ex,
                                None if a.quiet else TextProgress(), cluster_gap=a.cluster_gap)
    lm = r.lambda_max
    print(f'configurations: {len(r.configurations)} solved, {r.ik_failures} IK failures, '
          f'{r.incompetent} incompetent; wall time {r.wall_time:.1f} s')
    if lm.size:
        print(f'lambda_max: min {lm.min():.4f}  median {np.median(lm):.4f}  max {lm.max():.4f}')
    print(f'attainable lambda_max: {format_intervals(r.attainable)}')
    print(f'allowable payload range: {format_intervals(r.allowable)}')
    write_sweep_outputs(r, out)
    print(f'wrote {out}/sweep.json, sweep_curves.csv and figures')


def _cmd_inertia(a: argparse.Namespace, problem: Problem, out: Path,
                 ap: argparse.ArgumentParser) -> None:
    sc = problem.scenario()
    _named(sc, a.configuration, ap)
    res: dict[str, SensitivityResult] = {}
    for name in a.configuration:
        r = inertia_sensitivity(problem, name, a.lam, a.coefficients)
        res[name] = r
        print(f'{name}: lambda {r.lambda_value:.4f} ({r.lambda_source}), mass '
              f'{r.mass:.5g} kg; tau_max {np.nanmin(r.tau_max):.4g}..'
              f'{np.nanmax(r.tau_max):.4g} N m; phi_b_max '
              f'{np.degrees(np.nanmin(r.phi_b_max)):.4g}..'
              f'{np.degrees(np.nanmax(r.phi_b_max)):.4g} deg; '
              f'{r.status.count("singular")} singular')
    files = plot_inertia_sensitivity(res, out, 'inertia')
    write_json({'scenario': sc.name, 'task_overrides': problem.overrides(), 'results': res},
               out / 'inertia.json')
    print('wrote', ', '.join(str(f) for f in files), out / 'inertia.json')


def main(argv: list[str] | None = None) -> int:
    """``ffsm_study {curves,sweep,inertia}``; exit status 0 on success, 2 on bad input."""
    ap = build_parser()
    a = ap.parse_args(argv)
    out = Path(a.output)
    try:
        problem = Problem(a.scenario, TaskSpec(dt=a.dt or None))
        problem.scenario()
    except ProblemError as exc:
        ap.error(str(exc))
    except (FileNotFoundError, ValueError, KeyError, OSError) as exc:
        ap.error(f'--scenario: {exc}')
    try:
        out.mkdir(parents=True, exist_ok=True)
        if a.command == 'curves':
            _cmd_curves(a, problem, out, ap)
        elif a.command == 'sweep':
            _cmd_sweep(a, problem, out)
        else:
            _cmd_inertia(a, problem, out, ap)
    except KeyboardInterrupt:
        print('ffsm_study: interrupted', file=sys.stderr)
        return 130
    except (ValueError, KeyError, OSError, ImportError, RuntimeError) as exc:
        print(f'ffsm_study: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
