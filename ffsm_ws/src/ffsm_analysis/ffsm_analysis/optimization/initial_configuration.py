"""Maximum-payload initial configuration by particle swarm optimization (Section 4, Eqs. 22-25).

Step 2 of Section 4, for each particle (a seed q_r of the joint angles):

1. solve the IK of Eqs. 22-23 from q_r to the fixed end-effector pose x_e_ini -> q_ini;
2. compute the MLCC lambda_max of the task started from q_ini (Fig. 2);
3. fitness ``-lambda_max`` (Eq. 24, maximizing lambda_max as a minimization).

Fitness values (smaller is better; the ranking is always competent < incompetent < IK failure):

=====================  ===================  ==========================================
seed outcome           maximize (default)   ``minimize=True`` (contrast run, config. B)
=====================  ===================  ==========================================
competent, lambda_max  ``-lambda_max``      ``+lambda_max``
incompetent            ``0.0`` (= -0)       ``INCOMPETENT_MINIMIZE`` (1e300 > any lambda)
IK failure             ``+inf``             ``+inf``
=====================  ===================  ==========================================

For the maximum-payload search an incompetent configuration (lambda_max = 0) is naturally the
worst real value.  In the contrast run that same 0 would be the *minimum*, and the swarm would
"find" a configuration that cannot do the task at all; incompetent seeds are therefore ranked
after every competent one (1e300 > any lambda_upper), and IK failures (no configuration at all)
after those.  A *competent* seed with lambda_max = 0 (the task is feasible only without payload)
is a genuine configuration and keeps fitness 0.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
import math
import time
from typing import Any, NamedTuple

import numpy as np

from ffsm_analysis.capacity.breakdown import evaluate_capacity
from ffsm_analysis.capacity.mlcc import MlccResult, evaluate_mlcc
from ffsm_analysis.motion.ik import IkResult
from ffsm_analysis.motion.tracking import RunCanceled, TrajectoryTracker
from ffsm_analysis.optimization.pso import PsoSettings, check_bounds, particle_swarm
from ffsm_analysis.optimization.stopping import final_cancel
from ffsm_analysis.scenario.parallel import Executor, SerialExecutor
from ffsm_analysis.scenario.problem import Problem, as_problem

INCOMPETENT_MINIMIZE = 1e300
IK_FAILURE = math.inf

# callback(generation, best lambda_max so far (nan: none valid yet), evaluations, elapsed) -> stop?
ProgressCallback = Callable[[int, float, int, float], Any]


class SeedEvaluation(NamedTuple):
    """Outcome of one particle: fitness, lambda_max, IK success, line-search evaluations."""

    fitness: float
    lambda_max: float
    ik_ok: bool
    mlcc_evaluations: int


def fitness_value(ik_ok: bool, competent: bool, lambda_max: float, minimize: bool) -> float:
    """Fitness of one seed (module table; Eq. 24 for competent seeds)."""
    if not ik_ok:
        return IK_FAILURE
    if not competent:
        return INCOMPETENT_MINIMIZE if minimize else 0.0
    return float(lambda_max) if minimize else -float(lambda_max)


def lambda_of_fitness(f: float, minimize: bool) -> float:
    """lambda_max of a fitness value; ``nan`` where no valid configuration stands behind it."""
    if minimize:
        return float(f) if f < INCOMPETENT_MINIMIZE else math.nan
    return -float(f) + 0.0 if math.isfinite(f) else math.nan


def solve_seed(problem: Problem | Any, q_r: np.ndarray
               ) -> tuple[IkResult, TrajectoryTracker | None]:
    """IK from seed q_r (Eq. 22) and, on success, the tracker of the task from q_ini.

    ``problem``: a :class:`~ffsm_analysis.scenario.problem.Problem` (a scenario: its default
    problem).
    """
    return as_problem(problem).solve_seed(q_r)


def evaluate_seed(problem: Problem, minimize: bool, q_r: np.ndarray) -> SeedEvaluation:
    """Fitness of seed q_r on this process's copy of the problem's system (Section 4, Step 2).

    Top-level and picklable, for process pools and dask workers.
    """
    ik, tracker = problem.solve_seed(q_r)
    if tracker is None:
        return SeedEvaluation(IK_FAILURE, 0.0, False, 0)
    payload, _, search = problem.resolved()
    res = evaluate_mlcc(tracker, payload, search, complete_motion=False)
    return SeedEvaluation(fitness_value(True, res.competent, res.lambda_max, minimize),
                          float(res.lambda_max), True, int(res.evaluations))


@dataclass(frozen=True)
class SeedFitness:
    """Picklable ``q_r -> SeedEvaluation`` bound to a problem."""

    problem: Problem
    minimize: bool = False

    def __call__(self, q_r: np.ndarray) -> SeedEvaluation:
        return evaluate_seed(self.problem, self.minimize, q_r)


def _best_mlcc(problem: Problem, q_r: np.ndarray, breakdown: float | None,
               cancel: Callable[[], bool] | None = None
               ) -> tuple[IkResult, MlccResult | None]:
    """The best seed's IK and its MLCC recomputed here (with the capacity breakdown if asked).

    Every run takes ``cancel()``; a stopped MLCC is None (the IK is bounded by its iterations).
    """
    payload, _, search = problem.resolved()
    ik, tracker = problem.solve_seed(q_r)
    if tracker is None:
        return ik, None
    try:
        if breakdown is not None:
            return ik, evaluate_capacity(tracker, payload, search, breakdown, cancel)
        return ik, evaluate_mlcc(tracker, payload, search, cancel=cancel)
    except RunCanceled:
        return ik, None


def _final(problem: Problem, pr: Any, breakdown: float | None,
           cancel: Callable[[], bool] | None) -> tuple[IkResult | None, MlccResult | None, bool]:
    """IK, MLCC and ``canceled`` of the swarm's best seed (none before a first generation).

    The MLCC takes ``cancel()``; after a stop only a short grace (``optimization.stopping``):
    a stopped MLCC is None, and the run then counts as canceled.
    """
    if not pr.generations_done:
        return None, None, bool(pr.canceled)
    ik, mlcc = _best_mlcc(problem, pr.x_best, None if pr.canceled else breakdown,
                          final_cancel(cancel, pr.canceled))
    return ik, mlcc, bool(pr.canceled or (mlcc is None and ik.success))


class _SwarmMap:
    """``map_fn`` of the swarm: one generation through the executor, bit-identical seeds once.

    ``stats``: line-search evaluations (``mlcc``), IK failures (``ik_fail``) and cache hits.
    """

    def __init__(self, executor: Executor, cancel: Callable[[], bool] | None,
                 cache: bool) -> None:
        self.ex, self.cancel, self.cache = executor, cancel, cache
        self.seen: dict[bytes, SeedEvaluation] = {}
        self.stats = {'mlcc': 0, 'ik_fail': 0, 'hits': 0}

    def __call__(self, fn: Callable[[np.ndarray], SeedEvaluation], xs: list) -> list[float]:
        keys = [np.asarray(x, dtype=float).tobytes() for x in xs]
        todo: dict[bytes, np.ndarray] = {}
        for k, x in zip(keys, xs, strict=True):
            if not (self.cache and k in self.seen) and k not in todo:
                todo[k] = x
        outs = self.ex.map(fn, list(todo.values()), self.cancel)
        fresh = dict(zip(todo, outs, strict=True))
        for out in outs:
            self.stats['mlcc'] += out.mlcc_evaluations
        self.stats['hits'] += len(xs) - len(todo)
        if self.cache:
            self.seen.update(fresh)
        results = [fresh[k] if k in fresh else self.seen[k] for k in keys]
        self.stats['ik_fail'] += sum(not r.ik_ok for r in results)
        return [r.fitness for r in results]


@dataclass
class OptimizationResult:
    """Best seed/configuration, its MLCC (recomputed in the master) and run statistics."""

    q_r_best: np.ndarray
    q_ini_best: np.ndarray | None        # None when every seed failed the IK
    mlcc: MlccResult | None
    lambda_best: float                   # nan when no valid configuration was found
    history: list[float]                 # best lambda_max after each generation (Figs. 4-5)
    evaluations: int                     # particle evaluations (cache hits included)
    mlcc_evaluations: int                # line-search (tracking) evaluations of the swarm
    ik_failures: int
    wall_time: float                     # s
    generations_done: int
    canceled: bool
    minimize: bool
    fitness_best: float = math.inf
    fitness_history: list[float] = field(default_factory=list)
    cache_hits: int = 0
    settings: PsoSettings = field(default_factory=PsoSettings)
    scenario: str = ''


def optimize_initial_configuration(
        problem: Problem | Any,
        settings: PsoSettings | Mapping[str, Any] | None = None,
        executor: Executor | None = None, callback: ProgressCallback | None = None, *,
        minimize: bool = False, bounds: tuple[Sequence[float], Sequence[float]] | None = None,
        cache: bool = True,
        cancel: Callable[[], bool] | None = None,
        breakdown: float | None = None) -> OptimizationResult:
    """Search the seed q_r whose IK configuration q_ini has the largest MLCC (Section 4).

    ``problem``: a :class:`~ffsm_analysis.scenario.problem.Problem` (a scenario: its default
    problem).
    ``settings``: a :class:`PsoSettings`, or a mapping applied over the scenario's ``pso``
    section (None: that section as is).  ``bounds`` defaults to the joint limits
    [q_min, q_max].  ``executor.map`` evaluates each generation (default: serial); results do
    not depend on it.  ``callback(generation, lambda_best, evaluations, elapsed)`` may return True
    to stop after the current generation.  ``minimize=True`` is the contrast run (smallest MLCC).
    ``cache`` skips re-evaluating bit-identical seeds.  ``cancel()`` is polled between particle
    evaluations: True stops the run within one evaluation (the interrupted generation is
    discarded, the best so far returned with ``canceled``; its MLCC too: :func:`_final`).
    ``breakdown`` (a near-singular
    threshold): the best configuration's MLCC is recomputed with its capacity breakdown
    (:func:`ffsm_analysis.capacity.breakdown.evaluate_capacity`).
    """
    t0 = time.perf_counter()
    problem = as_problem(problem)
    sc = problem.scenario()
    if isinstance(settings, PsoSettings):
        st = settings.validated()
    else:
        st = PsoSettings.from_dict(settings, base=PsoSettings.from_dict(sc.pso))
    n = sc.system.n
    lo, hi = (sc.system.q_min, sc.system.q_max) if bounds is None else bounds
    lo, hi = check_bounds(lo, hi)
    if lo.size != n:
        raise ValueError(f'bounds: expected {n} joint angles, got {lo.size}')
    fit = SeedFitness(problem.validate(), bool(minimize))
    ex = executor or SerialExecutor()

    map_fn = _SwarmMap(ex, cancel, cache)
    stats = map_fn.stats

    def progress(k: int, f: float, evals: int, elapsed: float) -> Any:
        return callback(k, lambda_of_fitness(f, minimize), evals, elapsed) if callback else None

    pr = particle_swarm(fit, lo, hi, st, map_fn=map_fn, callback=progress)

    ik, mlcc, canceled = _final(problem, pr, breakdown, cancel)
    lam = (math.nan if mlcc is None or (not mlcc.competent and minimize)
           else float(mlcc.lambda_max))
    return OptimizationResult(
        q_r_best=pr.x_best, q_ini_best=ik.q.copy() if ik is not None and ik.success else None,
        mlcc=mlcc,
        lambda_best=lam, history=[lambda_of_fitness(f, minimize) for f in pr.history],
        evaluations=pr.evaluations, mlcc_evaluations=stats['mlcc'],
        ik_failures=stats['ik_fail'], wall_time=time.perf_counter() - t0,
        generations_done=pr.generations_done, canceled=canceled, minimize=bool(minimize),
        fitness_best=pr.f_best, fitness_history=list(pr.history), cache_hits=stats['hits'],
        settings=st, scenario=problem.label())
