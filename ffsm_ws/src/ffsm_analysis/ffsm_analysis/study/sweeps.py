"""Configuration sweeps over random initial configurations (Section 5.3).

N random IK seeds q_r -> q_ini (Eqs. 22-23) -> MLCC (Fig. 2) and constraint curves per
configuration; the attainable lambda_max ranges (a union of intervals)
and the allowable payload range of the task (union of the feasible sets), in parallel through an
:class:`~ffsm_analysis.scenario.parallel.Executor`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import dataclasses
from dataclasses import dataclass, field
import math
import time
from typing import Any

import numpy as np

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.scenario.parallel import (
    EvaluationCanceled,
    Executor,
    SerialExecutor,
)
from ffsm_analysis.scenario.problem import Problem, as_problem
from ffsm_analysis.study.curves import (
    SINGULAR,
    ConstraintCurves,
    Progress,
    SingularBounds,
    check_lambdas,
    curves_of_tracker,
)
from ffsm_analysis.study.intervals import (
    Interval,
    add_feasible_point,
    allowable_range,
    cluster_values,
    feasible_intervals,
)
from ffsm_analysis.study.serialization import jsonable


# --- configuration sweep ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)     # arrays: no element-wise ==
class ConfigurationRecord:
    """One random initial configuration of a sweep (Section 5.3): IK, MLCC and curves.

    ``q_r``: the IK seed, ``q_ini``: the initial configuration it solves to (Eqs. 22-23) [rad];
    ``competent``, ``lambda_max``, ``binding`` (constraint kind), ``binding_index``,
    ``binding_time`` [s], ``mlcc_tau_max`` [N m], ``mlcc_phi_b_max`` [rad] and
    ``mlcc_evaluations``: its MLCC (Fig. 2); ``feasible_set``: its feasible lambda intervals
    on the grid refined with a competent lambda_max; ``curves``: its constraint curves.
    Without an IK solution (``ik_ok`` False) only the first four fields are meaningful.
    """

    index: int
    q_r: np.ndarray
    ik_ok: bool
    ik_message: str
    q_ini: np.ndarray | None = None
    competent: bool = False
    lambda_max: float = 0.0
    binding: str = ''
    binding_index: int = -1
    binding_time: float = math.nan
    mlcc_tau_max: float = math.nan
    mlcc_phi_b_max: float = math.nan
    mlcc_evaluations: int = 0
    feasible_set: list[Interval] = field(default_factory=list)
    curves: ConstraintCurves | None = None


def evaluate_configuration(problem: Problem, index: int, q_r: np.ndarray,
                           lambdas: Sequence[float],
                           singular: SingularBounds = SINGULAR) -> ConfigurationRecord:
    """IK from seed q_r, MLCC and constraint curves on this worker's copy of the system.

    Top-level and picklable (process pools, dask workers).  ``feasible_set`` is left empty (the
    sweep fills it in).
    """
    ik, tracker = problem.solve_seed(q_r)
    q_r = np.asarray(q_r, dtype=float).copy()
    if tracker is None:
        return ConfigurationRecord(index=int(index), q_r=q_r, ik_ok=False, ik_message=ik.message)
    payload, _, search = problem.resolved()
    m = evaluate_mlcc(tracker, payload, search)
    return ConfigurationRecord(
        index=int(index), q_r=q_r, ik_ok=True, ik_message=ik.message, q_ini=ik.q.copy(),
        competent=bool(m.competent), lambda_max=float(m.lambda_max),
        binding='unreachable' if m.unreachable else m.binding.kind_name,
        binding_index=int(m.binding.index),
        binding_time=float(m.binding.time), mlcc_tau_max=float(m.tau_max),
        mlcc_phi_b_max=float(m.phi_b_max), mlcc_evaluations=int(m.evaluations),
        curves=curves_of_tracker(tracker, payload, lambdas, singular))


@dataclass
class ConfigurationJob:
    """Picklable ``(index, q_r) -> evaluate_configuration(...)`` bound to the sweep settings."""

    problem: Problem
    lambdas: tuple[float, ...]
    singular: SingularBounds = SINGULAR

    def __call__(self, item: tuple[int, np.ndarray]) -> ConfigurationRecord:
        index, q_r = item
        return evaluate_configuration(self.problem, index, q_r, self.lambdas, self.singular)


@dataclass
class SweepResult:
    """Outcome of :func:`configuration_sweep` (configurations in seed order)."""

    scenario: str
    seed: int
    n_requested: int
    lambdas: np.ndarray
    configurations: list[ConfigurationRecord]  # IK successes, each with its curves
    ik_failures: int
    failed_indices: list[int]
    attainable: list[Interval]                # clusters of competent lambda_max values
    allowable: list[Interval]                 # union of the configurations' feasible sets
    cluster_gap: float
    done: int                                 # seeds processed (< n_requested if canceled)
    canceled: bool
    wall_time: float
    workers: int = 1
    incompetent: int = 0
    # What the problem set (Problem.overrides()), stored under the JSON key 'task_overrides'.
    problem_inputs: dict[str, Any] = field(default_factory=dict)

    @property
    def lambda_max(self) -> np.ndarray:
        """lambda_max of every solved configuration (incompetent ones as 0)."""
        return np.array([c.lambda_max for c in self.configurations], dtype=float)

    def to_dict(self, include_curves: bool = True) -> dict[str, Any]:
        """JSON-ready summary (NaN as null, angles in rad)."""
        confs = [jsonable(c) for c in self.configurations]
        if not include_curves:
            for d in confs:
                del d['curves']
        return jsonable({
            'scenario': self.scenario, 'seed': self.seed, 'n_requested': self.n_requested,
            'done': self.done, 'canceled': self.canceled, 'ik_failures': self.ik_failures,
            'failed_indices': self.failed_indices, 'incompetent': self.incompetent,
            'workers': self.workers, 'wall_time_s': self.wall_time,
            'task_overrides': self.problem_inputs, 'lambdas': self.lambdas,
            'cluster_gap': self.cluster_gap, 'attainable': self.attainable,
            'allowable': self.allowable, 'configurations': confs})


def _with_feasible_set(r: ConfigurationRecord, lam: np.ndarray) -> ConfigurationRecord:
    """``r`` with its feasible set: grid intervals, refined with a competent lambda_max."""
    ivs = r.curves.intervals
    return dataclasses.replace(r, feasible_set=add_feasible_point(lam, ivs, r.lambda_max)
                               if r.competent else list(ivs))


def random_seeds(n: int, seed: int, q_min: np.ndarray, q_max: np.ndarray) -> np.ndarray:
    """(n, dof) seeds q_r uniform in [q_min, q_max] from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    return rng.uniform(q_min, q_max, size=(n, np.asarray(q_min).size))


def _positive_int(value: Any, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f'{name}: must be an integer >= {minimum}, got {value!r}')
    return int(value)


def configuration_sweep(problem: Problem | Any, n_configurations: int, seed: int,
                        lambdas: Sequence[float], executor: Executor | None = None,
                        progress: Progress | None = None,
                        cancel: Callable[[], bool] | None = None, *,
                        chunk_size: int | None = None, cluster_gap: float = 0.02,
                        singular: SingularBounds = SINGULAR) -> SweepResult:
    """Load-carrying capacity over random initial configurations (Section 5.3).

    ``problem``: a :class:`Problem` (a scenario name/source: its default problem); it goes to
    every worker, which rebuilds the system from its source.

    Seeds q_r are drawn uniformly in the joint limits (all up front, so results depend only on
    ``seed``); each one is solved by the IK to x_e_ini (failures counted and skipped), then its
    MLCC and constraint curves are computed by ``executor`` (default serial) in chunks of
    ``chunk_size`` items (default: 1 serial, else 2 per worker).  ``progress(done, total,
    elapsed)`` runs after each chunk; ``cancel()`` returning True stops within one configuration.
    ``attainable``: competent lambda_max values clustered with ``cluster_gap``.  Each solved
    configuration gets a ``feasible_set``: its grid intervals refined with its (feasible)
    lambda_max; ``allowable`` is the union of the grid points feasible for at least one
    configuration and of these feasible sets.
    """
    t0 = time.perf_counter()
    problem = as_problem(problem)
    n = _positive_int(n_configurations, 'n_configurations')
    seed = _positive_int(seed, 'seed', 0)
    lam = check_lambdas(lambdas)
    if not (math.isfinite(float(cluster_gap)) and cluster_gap >= 0.0):
        raise ValueError(f'cluster_gap: must be finite and >= 0, got {cluster_gap!r}')
    ex = executor or SerialExecutor()
    workers = max(int(getattr(ex, 'workers', 1) or 1), 1)
    chunk = (1 if workers == 1 else 2 * workers) if chunk_size is None else \
        _positive_int(chunk_size, 'chunk_size')
    sc = problem.validate().scenario()              # reject a bad task here, not in workers
    seeds = random_seeds(n, seed, sc.system.q_min, sc.system.q_max)
    job = ConfigurationJob(problem, tuple(float(x) for x in lam), singular)
    items = [(i, seeds[i]) for i in range(n)]
    results: list[ConfigurationRecord] = []
    canceled = False
    for start in range(0, n, chunk):
        try:
            results.extend(ex.map(job, items[start:start + chunk], cancel))
        except EvaluationCanceled:      # within one configuration; the chunk is discarded
            canceled = True
            break
        if progress is not None:
            progress(len(results), n, time.perf_counter() - t0)
        if len(results) < n and cancel is not None and cancel():
            canceled = True
            break
    solved = [_with_feasible_set(r, lam) for r in results if r.ik_ok]
    failed = [r.index for r in results if not r.ik_ok]
    competent = [r.lambda_max for r in solved if r.competent]
    masks = np.array([r.curves.feasible for r in solved], dtype=bool).reshape(-1, lam.size)
    allowable = allowable_range([feasible_intervals(lam, masks.any(axis=0))]
                                + [r.feasible_set for r in solved]) if solved else []
    return SweepResult(
        scenario=problem.label(), seed=seed, n_requested=n, lambdas=lam, configurations=solved,
        ik_failures=len(failed), failed_indices=failed,
        attainable=cluster_values(competent, cluster_gap), allowable=allowable,
        cluster_gap=float(cluster_gap), done=len(results), canceled=canceled,
        wall_time=time.perf_counter() - t0, workers=workers,
        incompetent=len(solved) - len(competent), problem_inputs=problem.overrides())
