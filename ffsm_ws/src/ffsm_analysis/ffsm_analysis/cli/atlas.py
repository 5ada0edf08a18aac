"""``ffsm_atlas``: the capacity atlas (:mod:`ffsm_analysis.study.atlas`) from the command line.

Serial (``--workers 1``), a local process pool (``--workers N``, 0: all cores) or a Dask
cluster (``--scheduler tcp://host:8786``); a ``tqdm`` progress bar (cells, best lambda_max,
rate, ETA); ``--resume`` finishes a study that was stopped or killed, from its store.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from ffsm_analysis.capacity.mlcc import SearchSettings
from ffsm_analysis.cli.study import _float_arg, _int_arg
from ffsm_analysis.scenario.parallel import make_executor, scenario_key
from ffsm_analysis.scenario.problem import Problem, TaskSpec
from ffsm_analysis.study.atlas import AtlasError, AtlasSpec, GoalGrid, plan_atlas, run_atlas


def _floats(n: int) -> Any:
    def parse(text: str) -> tuple[float, ...]:
        try:
            v = tuple(float(x) for x in text.split(','))
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f'expected {n} comma-separated numbers, got '
                                             f'{text!r}') from exc
        if len(v) != n or not all(math.isfinite(x) for x in v):
            raise argparse.ArgumentTypeError(f'expected {n} finite numbers, got {text!r}')
        return v
    return parse


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``ffsm_atlas``."""
    ap = argparse.ArgumentParser(prog='ffsm_atlas', description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='paper', help='scenario name or YAML path')
    ap.add_argument('--output', required=True, help='store folder (Parquet chunks, manifest)')
    ap.add_argument('--resume', action='store_true', help='finish the atlas stored in --output')
    ap.add_argument('--grid', choices=('box', 'shell'), default='box')
    ap.add_argument('--lower', type=_floats(3), default=(-1.0, -1.0, -1.0),
                    help='box: lowest goal offset dx,dy,dz from the start position [m]')
    ap.add_argument('--upper', type=_floats(3), default=(1.0, 1.0, 1.0),
                    help='box: highest goal offset dx,dy,dz [m]')
    ap.add_argument('--points', type=_floats(3), default=(3.0, 3.0, 1.0),
                    help='box: points per axis nx,ny,nz')
    ap.add_argument('--radii', type=float, nargs='+', default=[], help='shell: radii [m]')
    ap.add_argument('--directions', type=_int_arg(1), default=12,
                    help='shell: directions per radius')
    ap.add_argument('--orientation', type=_floats(3), action='append', default=None,
                    help='goal rotation phi_1,phi_2,phi_3 [rad] (R = Rz Ry Rx, inertial axes); '
                         'repeatable; default 0,0,0')
    ap.add_argument('--configuration', nargs='*', default=None,
                    help='named initial configurations (default: all of the scenario unless '
                         '--ik-seeds)')
    ap.add_argument('--ik-seeds', type=_int_arg(0), default=0,
                    help='random IK seeds solved to x_e_ini, each one more configuration')
    ap.add_argument('--seed', type=_int_arg(0), default=1)
    ap.add_argument('--breakdown', action='store_true', help='per-family limits per cell')
    ap.add_argument('--search-step', type=_float_arg(0.0, 1.0, open_lo=True), default=None,
                    help='MLCC initial step (default: the scenario)')
    ap.add_argument('--search-refinements', type=_int_arg(0), default=None)
    ap.add_argument('--dt', type=_float_arg(0.0, 10.0, open_lo=True), default=None,
                    help='control period override [s]')
    ap.add_argument('--chunk-size', type=_int_arg(1), default=None,
                    help='cells per task (default: sized from a measured cell, ~2 s per task)')
    ap.add_argument('--task-seconds', type=_float_arg(0.0, 3600.0, open_lo=True), default=2.0,
                    help='target seconds per task when sizing chunks (large clusters: more, '
                         'so that the scheduler keeps up; default %(default)s)')
    ap.add_argument('--workers', type=_int_arg(0), default=1, help='0: all cores, 1: serial')
    ap.add_argument('--scheduler', default='', help='dask scheduler address (tcp://host:8786)')
    ap.add_argument('--quiet', action='store_true', help='no progress bar')
    return ap


def spec_from_args(a: argparse.Namespace) -> AtlasSpec:
    """The atlas spec of parsed arguments."""
    from ffsm_analysis.scenario.parallel import cached_scenario

    key = scenario_key(a.scenario)
    sc = cached_scenario(key)
    search = None
    if a.search_step is not None or a.search_refinements is not None:
        st = sc.search
        search = SearchSettings(
            a.search_step if a.search_step is not None else st.initial_step,
            a.search_refinements if a.search_refinements is not None else st.max_refinements,
            st.lambda_upper)
    problem = Problem(key, TaskSpec(dt=a.dt), search=search)
    names = a.configuration
    if names is None:
        names = [] if a.ik_seeds else sorted(sc.named_configurations)
    pts = tuple(int(p) for p in a.points)
    grid = GoalGrid(a.grid, tuple(a.lower), tuple(a.upper), pts, tuple(a.radii), a.directions)
    return AtlasSpec(problem, grid, tuple(a.orientation or [(0.0, 0.0, 0.0)]), tuple(names),
                     a.ik_seeds, a.seed, a.breakdown)


class TqdmProgress:
    """tqdm bar over cells with the best lambda_max so far."""

    def __init__(self, total: int, quiet: bool) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit='cell', disable=quiet, file=sys.stderr,
                        dynamic_ncols=True)
        self.last = 0

    def __call__(self, done: int, total: int, best: float, _elapsed: float,
                 _computed: int = 0) -> None:
        self.bar.update(done - self.last)
        self.last = done
        if not math.isnan(best):
            self.bar.set_postfix(best=f'{best:.4f}', refresh=False)

    def close(self) -> None:
        self.bar.close()


def main(argv: list[str] | None = None) -> int:
    """Run the atlas; 0 on success, 1 on a bad spec/store, 2 on bad arguments."""
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        spec = spec_from_args(a)
        plan = plan_atlas(spec)
    except (AtlasError, ValueError, KeyError) as exc:
        print(f'ffsm_atlas: {exc}', file=sys.stderr)
        return 1
    n = len(plan[2])
    bar = None
    try:
        with make_executor(a.workers, a.scheduler, scenario=spec.scenario) as ex:
            print(f'{type(ex).__name__} with {ex.workers} worker(s): {n} cells '
                  f'({len(plan[1])} configurations, {plan[3]} IK failures)', file=sys.stderr)
            bar = TqdmProgress(n, a.quiet)
            r = run_atlas(plan[0], a.output, ex, resume=a.resume, chunk_size=a.chunk_size,
                          progress=bar, plan=plan, task_seconds=a.task_seconds)
    except AtlasError as exc:
        print(f'ffsm_atlas: {exc}', file=sys.stderr)
        return 1
    finally:
        if bar is not None:
            bar.close()
    print(json.dumps({'store': str(r.path), 'cells': r.n_cells, 'cells_done': r.cells_done,
                      'cells_computed': r.cells_computed, 'chunks': r.chunks,
                      'chunk_size': r.chunk_size, 'wall_time_s': round(r.wall_time, 3),
                      'summary': r.summary}, default=str))
    return 0


if __name__ == '__main__':
    sys.exit(main())
