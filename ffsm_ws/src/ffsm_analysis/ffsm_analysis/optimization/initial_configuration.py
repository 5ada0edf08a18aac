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
from ffsm_analysis.capacity.mlcc import MlccResult, conclusive_bound, evaluate_mlcc
from ffsm_analysis.motion import kernel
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
    """Outcome of one particle: fitness, lambda_max, IK success, line-search evaluations.

    ``samples``: path samples the compiled kernel simulated for it (``motion.kernel.STATS``);
    ``pruned``: the evaluation stopped at its threshold (:func:`evaluate_seed`), so ``fitness``
    and ``lambda_max`` are bounds that only say "not better than the threshold".
    """

    fitness: float
    lambda_max: float
    ik_ok: bool
    mlcc_evaluations: int
    samples: int = 0
    pruned: bool = False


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


def search_bounds(threshold: float | None, minimize: bool) -> tuple[float | None, float | None]:
    """``(floor, ceiling)`` of the MLCC search that decide ``fitness < threshold`` exactly.

    Maximizing, fitness ``-lambda`` beats ``threshold`` iff the seed is competent with
    ``lambda > -threshold`` (an incompetent 0.0 never beats a finite threshold, all <= 0):
    floor ``-threshold``.  Minimizing, ``lambda`` beats it iff ``lambda < threshold``
    (incompetent 1e300 and IK failure never beat a competent threshold): ceiling
    ``threshold``.  A threshold that any valid seed beats (IK failure; incompetent when
    minimizing) gives no bound.
    """
    if threshold is None:
        return None, None
    if minimize:
        return (None, float(threshold)) if threshold < INCOMPETENT_MINIMIZE else (None, None)
    return (-float(threshold), None) if math.isfinite(threshold) else (None, None)


def evaluate_seed(problem: Problem, minimize: bool, q_r: np.ndarray,
                  threshold: float | None = None) -> SeedEvaluation:
    """Fitness of seed q_r on this process's copy of the problem's system (Section 4, Step 2).

    ``threshold`` (the particle's personal best fitness; None: the exact fitness): the value is
    only needed where it is smaller.  The result is then exact whenever ``fitness <
    threshold``; otherwise it may be ``pruned``: a value ``>= threshold`` (a bound) after a
    search stopped early (``capacity.mlcc.repeated_line_search`` ``floor``/``ceiling``), or
    ``threshold`` itself without any run when no lambda in [0, lambda_upper] can beat it.  So
    ``fitness < threshold`` is decided exactly as by the full evaluation.

    Top-level and picklable, for process pools and dask workers.
    """
    ik, tracker = problem.solve_seed(q_r)
    if tracker is None:
        return SeedEvaluation(IK_FAILURE, 0.0, False, 0)
    payload, _, search = problem.resolved()
    floor, ceiling = search_bounds(threshold, minimize)
    if conclusive_bound(search, floor, ceiling) is not None:
        return SeedEvaluation(float(threshold), lambda_of_fitness(threshold, minimize), True, 0,
                              0, True)
    before = kernel.STATS['samples']
    res = evaluate_mlcc(tracker, payload, search, complete_motion=False, floor=floor,
                        ceiling=ceiling)
    samples = kernel.STATS['samples'] - before
    lam = float(res.lambda_max)
    fit = ((lam if minimize else -lam) if res.pruned
           else fitness_value(True, res.competent, lam, minimize))
    return SeedEvaluation(fit, lam, True, int(res.evaluations), int(samples), res.pruned)


@dataclass(frozen=True)
class SeedFitness:
    """Picklable ``q_r -> SeedEvaluation`` bound to a problem."""

    problem: Problem
    minimize: bool = False

    def __call__(self, q_r: np.ndarray) -> SeedEvaluation:
        return evaluate_seed(self.problem, self.minimize, q_r)


@dataclass(frozen=True)
class ThresholdFitness:
    """Picklable ``(q_r, threshold) -> SeedEvaluation``: :func:`evaluate_seed` with a threshold."""

    fitness: SeedFitness

    def __call__(self, item: tuple[np.ndarray, float | None]) -> SeedEvaluation:
        q_r, threshold = item
        return evaluate_seed(self.fitness.problem, self.fitness.minimize, q_r, threshold)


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

    ``prune`` (threshold-aware evaluation): the swarm hands each particle's personal best
    fitness as its threshold (``pso.particle_swarm``, ``takes_thresholds``) and
    :func:`evaluate_seed` may stop once the value cannot beat it.  Particles at one position
    share one evaluation with the largest of their thresholds (a bound ``>=`` it is ``>=`` the
    others).  The cache keeps exact values and bounds; a bound answers a later threshold it is
    ``>=``, otherwise the seed is evaluated again.
    ``stats``: line-search evaluations (``mlcc``), kernel ``samples``, IK failures
    (``ik_fail``), cache hits and ``pruned`` evaluations.
    """

    def __init__(self, executor: Executor, cancel: Callable[[], bool] | None,
                 cache: bool, prune: bool = False) -> None:
        self.ex, self.cancel, self.cache = executor, cancel, cache
        self.takes_thresholds = bool(prune)
        self.seen: dict[bytes, SeedEvaluation] = {}
        self.stats = {'mlcc': 0, 'samples': 0, 'ik_fail': 0, 'hits': 0, 'pruned': 0}

    def _known(self, key: bytes, threshold: float | None) -> bool:
        e = self.seen.get(key) if self.cache else None
        return e is not None and (not e.pruned or (threshold is not None
                                                   and e.fitness >= threshold))

    def __call__(self, fn: Callable[[np.ndarray], SeedEvaluation], xs: list,
                 thresholds: Sequence[float] | None = None) -> list[float]:
        keys = [np.asarray(x, dtype=float).tobytes() for x in xs]
        ts = [None] * len(xs) if thresholds is None else [float(t) for t in thresholds]
        todo: dict[bytes, tuple[np.ndarray, float | None]] = {}
        for k, x, t in zip(keys, xs, ts, strict=True):
            if self._known(k, t):
                continue
            if k in todo and todo[k][1] is not None:
                t = None if t is None else max(t, todo[k][1])
            elif k in todo:
                t = None
            todo[k] = (x, t)
        if thresholds is None:
            outs = self.ex.map(fn, [x for x, _ in todo.values()], self.cancel)
        else:
            outs = self.ex.map(ThresholdFitness(fn), list(todo.values()), self.cancel)
        fresh = dict(zip(todo, outs, strict=True))
        for out in outs:
            self.stats['mlcc'] += out.mlcc_evaluations
            self.stats['samples'] += out.samples
            self.stats['pruned'] += bool(out.pruned)
        self.stats['hits'] += len(xs) - len(todo)
        results = [fresh[k] if k in fresh else self.seen[k] for k in keys]
        if self.cache:
            self.seen.update(fresh)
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
    samples: int = 0                     # path samples the kernel simulated for the swarm
    pruned: int = 0                      # particle evaluations stopped at their threshold


def optimize_initial_configuration(
        problem: Problem | Any,
        settings: PsoSettings | Mapping[str, Any] | None = None,
        executor: Executor | None = None, callback: ProgressCallback | None = None, *,
        minimize: bool = False, bounds: tuple[Sequence[float], Sequence[float]] | None = None,
        cache: bool = True,
        cancel: Callable[[], bool] | None = None,
        breakdown: float | None = None, prune: bool = True) -> OptimizationResult:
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
    ``breakdown`` (a near-singular threshold): the best configuration's MLCC is recomputed with
    its capacity breakdown (:func:`ffsm_analysis.capacity.breakdown.evaluate_capacity`).
    ``prune`` (default): threshold-aware evaluation (:class:`_SwarmMap`), bit-identical results.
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
    map_fn = _SwarmMap(executor or SerialExecutor(), cancel, cache, prune)
    stats = map_fn.stats

    def progress(k: int, f: float, evals: int, elapsed: float) -> Any:
        return callback(k, lambda_of_fitness(f, minimize), evals, elapsed) if callback else None

    pr = particle_swarm(fit, lo, hi, st, map_fn=map_fn, callback=progress)

    ik, mlcc, canceled = _final(problem, pr, breakdown, cancel)
    lam = (math.nan if mlcc is None or (not mlcc.competent and minimize)
           else float(mlcc.lambda_max))
    return OptimizationResult(
        q_r_best=pr.x_best, q_ini_best=ik.q.copy() if ik is not None and ik.success else None,
        mlcc=mlcc, lambda_best=lam, history=[lambda_of_fitness(f, minimize) for f in pr.history],
        evaluations=pr.evaluations, mlcc_evaluations=stats['mlcc'],
        ik_failures=stats['ik_fail'], wall_time=time.perf_counter() - t0,
        generations_done=pr.generations_done, canceled=canceled, minimize=bool(minimize),
        fitness_best=pr.f_best, fitness_history=list(pr.history), cache_hits=stats['hits'],
        settings=st, scenario=problem.label(), samples=stats['samples'], pruned=stats['pruned'])
