"""Maximum-payload trajectory between two poses (issue #21, item 3; the paper's future work).

The paper checks one prescribed path.  Here the path between the start pose (the end effector
at ``q_ini``) and the goal pose is free, and so is its duration within bounds; each candidate is
scored by the ordinary MLCC search (Section 3.3) of the waypoint task it defines, and a global
optimizer (CMA-ES from the ``cma`` package, or the project's PSO of Eq. 25) maximizes lambda_max.

**Parameterization** (:class:`PathSpace`): the straight line plus a truncated sine series per
inertial axis, in the path parameter ``s`` of the trapezoid,

    p(s) = p_0 + s (p_1 - p_0) + sum_k sin(k pi s) c_k,        k = 1..K,  |c_k,i| <= d_max,
    R(s) = R_0 exp(s phi_1 + sum_k sin(k pi s) r_k),           phi_1 = log(R_0^T R_1),

and the duration ``T`` in ``[T_min, T_max]`` (rounded to the control grid), timed by the task's
trapezoid shape.  Why this one: the end poses hold exactly for every coefficient (``sin(k pi s)``
vanishes at s = 0, 1) and the end velocities are zero (``ds/dt`` is), so every candidate is a
valid task with no constraint handling; it is smooth (C-infinity in ``s``); ``x = 0`` is the
straight line, so the baseline is inside the space; few coefficients (3K + 1) sweep what matters
for the attitude ceiling, the area the payload sweeps about the system CoM (the orbital term
``m_L (p_L - c) x v_L``); and the candidate is written as an ordinary waypoint
:class:`~ffsm_analysis.motion.trajectory.EeTrajectory` (``knots`` points with exact velocities),
which
is *exactly* what is scored: feeding the result back as ``TaskDefinition.ee_trajectory``
reproduces its lambda_max.  A joint-space spline would need the end-pose constraints enforced
by the optimizer and would bypass the Cartesian tracking of Eqs. 10-13 that the MLCC checks.

**Objective** (minimized): ``-lambda_max`` for a competent candidate; an incompetent one
(infeasible even without payload) scores ``2 - t_fail / T`` in (1, 2], so the search is steered
toward paths that fail later, then not at all.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import dataclasses
from dataclasses import dataclass, field
import math
import time
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from ffsm_analysis.capacity.breakdown import DEFAULT_NEAR_SINGULAR, evaluate_capacity
from ffsm_analysis.capacity.duration import on_control_grid
from ffsm_analysis.capacity.mlcc import MlccResult, SearchSettings, evaluate_mlcc
from ffsm_analysis.motion.tracking import RunCanceled, TrackingTask, TrajectoryTracker
from ffsm_analysis.motion.trajectory import EeTrajectory, TaskError, TrapezoidalProfile
from ffsm_analysis.optimization.pso import PsoSettings, particle_swarm
from ffsm_analysis.optimization.stopping import final_cancel
from ffsm_analysis.scenario.parallel import EvaluationCanceled, Executor, SerialExecutor

METHODS = ('cma', 'pso')
MAX_HARMONICS = 8
MAX_KNOTS = 201


@dataclass(frozen=True)
class PathSpace:
    """Free paths from ``start`` to ``goal`` (inertial poses) and their durations (s).

    A point ``x`` of ``[-1, 1]^dimension`` is ``3K`` position coefficients (times
    ``max_deviation``, m), ``3K`` rotation coefficients when ``max_rotation_deviation`` > 0
    (times it, rad), and the duration when ``duration_max > duration_min`` (last entry,
    mapped linearly onto the bounds).  ``accel_fraction``: the trapezoid's acceleration (and
    deceleration) time over its duration.
    """

    start: pin.SE3
    goal: pin.SE3
    duration_min: float
    duration_max: float
    dt: float
    accel_fraction: float = 0.25
    harmonics: int = 2
    max_deviation: float = 1.0
    max_rotation_deviation: float = 0.0
    knots: int = 21

    def validated(self) -> PathSpace:
        """Check every field; ``TaskError`` names the field and the reason."""
        for name in ('duration_min', 'duration_max', 'dt'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise TaskError(f'{name}: must be finite and > 0 s, got {v}')
        if self.duration_max < self.duration_min:
            raise TaskError(f'duration_max: {self.duration_max} s is below duration_min '
                            f'{self.duration_min} s')
        if not (0.0 < self.accel_fraction <= 0.5):
            raise TaskError(f'accel_fraction: must be in (0, 0.5], got {self.accel_fraction}')
        if isinstance(self.harmonics, bool) or not 1 <= int(self.harmonics) <= MAX_HARMONICS:
            raise TaskError(f'harmonics: must be an integer in [1, {MAX_HARMONICS}], '
                            f'got {self.harmonics}')
        if not (math.isfinite(self.max_deviation) and self.max_deviation >= 0.0):
            raise TaskError(f'max_deviation: must be finite and >= 0 m, got '
                            f'{self.max_deviation}')
        if not (math.isfinite(self.max_rotation_deviation)
                and 0.0 <= self.max_rotation_deviation <= math.pi):
            raise TaskError('max_rotation_deviation: must be in [0, pi] rad, got '
                            f'{self.max_rotation_deviation}')
        if isinstance(self.knots, bool) or not 3 <= int(self.knots) <= MAX_KNOTS:
            raise TaskError(f'knots: must be an integer in [3, {MAX_KNOTS}], got {self.knots}')
        return self

    @property
    def free_duration(self) -> bool:
        """True when the duration is a decision variable."""
        return self.duration_max > self.duration_min

    @property
    def rotates(self) -> bool:
        """True when the orientation has coefficients of its own."""
        return self.max_rotation_deviation > 0.0

    @property
    def dimension(self) -> int:
        """Number of decision variables."""
        k = 3 * int(self.harmonics)
        return k * (2 if self.rotates else 1) + (1 if self.free_duration else 0)

    def duration_of(self, x: np.ndarray) -> float:
        """The candidate's duration (s), on the control grid."""
        if not self.free_duration:
            return on_control_grid(self.duration_min, self.dt)
        u = (float(np.clip(x[-1], -1.0, 1.0)) + 1.0) / 2.0
        return on_control_grid(self.duration_min + u * (self.duration_max - self.duration_min),
                               self.dt)

    def coefficients(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(K, 3) position coefficients c_k (m) and (K, 3) rotation coefficients r_k (rad)."""
        x = np.clip(np.asarray(x, dtype=float), -1.0, 1.0)
        if x.shape != (self.dimension,):
            raise TaskError(f'x: expected {self.dimension} values, got {x.shape}')
        k = int(self.harmonics)
        c = self.max_deviation * x[:3 * k].reshape(k, 3)
        r = (self.max_rotation_deviation * x[3 * k:6 * k].reshape(k, 3) if self.rotates
             else np.zeros((k, 3)))
        return c, r

    def sample(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """Positions (n, 3), rotations (n, 3, 3) and inertial ``[v; w]`` (n, 6) at times ``t``."""
        c, r = self.coefficients(x)
        duration = self.duration_of(x)
        ta = self.accel_fraction * duration
        s, ds, _ = TrapezoidalProfile(duration, ta, ta).evaluate(np.asarray(t, dtype=float))
        k = np.arange(1, int(self.harmonics) + 1)
        sin, dcos = np.sin(np.pi * np.outer(s, k)), np.pi * k * np.cos(np.pi * np.outer(s, k))
        p0, p1 = self.start.translation, self.goal.translation
        r0 = self.start.rotation
        phi1 = pin.log3(r0.T @ self.goal.rotation)
        pos = p0 + s[:, None] * (p1 - p0) + sin @ c
        lin = ds[:, None] * ((p1 - p0) + dcos @ c)
        phi = s[:, None] * phi1 + sin @ r
        dphi = ds[:, None] * (phi1 + dcos @ r)
        rot = np.array([r0 @ pin.exp3(p) for p in phi])
        # Inertial angular velocity of R_0 exp(phi(t)): R(t) Jr(phi) dphi/dt (right Jacobian).
        ang = np.array([rk @ (pin.Jexp3(p) @ dp) for rk, p, dp in zip(rot, phi, dphi,
                                                                         strict=True)])
        return pos, rot, np.c_[lin, ang]

    def trajectory(self, x: np.ndarray) -> EeTrajectory:
        """The waypoint trajectory of candidate ``x``: ``knots`` points, exact velocities."""
        t = np.linspace(0.0, self.duration_of(x), int(self.knots))
        pos, rot, vel = self.sample(x, t)
        pos[-1], rot[-1] = self.goal.translation, self.goal.rotation   # exact (rounding of exp)
        return EeTrajectory(t, pos, rot, vel).validated()


@dataclass(frozen=True)
class TrajectorySearch:
    """Optimizer settings: ``method`` ('cma' or 'pso'), ``budget`` (MLCC searches), ``seed``.

    ``sigma0``: CMA-ES initial step in the normalized space; ``population``: CMA-ES population
    or PSO swarm size (0: CMA-ES's default ``4 + 3 ln n``, 10 particles for PSO).
    """

    method: str = 'cma'
    budget: int = 600
    seed: int = 1
    sigma0: float = 0.3
    population: int = 0

    def validated(self, max_budget: int | None = None) -> TrajectorySearch:
        """Check every field; ``ValueError`` names the field and the reason."""
        if self.method not in METHODS:
            raise ValueError(f'method: one of {list(METHODS)}, got {self.method!r}')
        if isinstance(self.budget, bool) or not isinstance(self.budget, (int, np.integer)) \
                or self.budget < 1:
            raise ValueError(f'budget: must be an integer >= 1 evaluation, got {self.budget!r}')
        if max_budget is not None and self.budget > max_budget:
            raise ValueError(f'budget: {self.budget} evaluations exceed the limit {max_budget} '
                             '(node parameter max_trajectory_evaluations)')
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or not 0 <= self.seed < 2**32 - 1:
            raise ValueError(f'seed: must be an integer in [0, 2^32 - 2], got {self.seed!r}')
        if not (math.isfinite(self.sigma0) and 0.0 < self.sigma0 <= 1.0):
            raise ValueError(f'sigma0: must be in (0, 1], got {self.sigma0}')
        if isinstance(self.population, bool) or not 0 <= int(self.population) <= 1000:
            raise ValueError(f'population: must be an integer in [0, 1000], '
                             f'got {self.population!r}')
        return self


class CandidateScore(NamedTuple):
    """What a worker returns for one candidate (small and picklable)."""

    fitness: float
    lambda_max: float
    competent: bool
    runs: int


def fitness_of(result: MlccResult, duration: float) -> float:
    """``-lambda_max``, or ``2 - t_fail / T`` in (1, 2] when incompetent (module docstring)."""
    if result.competent:
        return -float(result.lambda_max)
    t = result.binding.time
    frac = min(max(t / duration, 0.0), 1.0) if math.isfinite(t) else 0.0
    return 2.0 - frac


@dataclass(frozen=True)
class CandidateFitness:
    """Scores a candidate by the MLCC search of its waypoint task (picklable for workers).

    ``problem``: a :class:`~ffsm_analysis.scenario.problem.Problem` (its tracker builds the task
    from
    ``q_ini`` with the limits in force) or, in-process, a ``(system, task, limits)`` triple.
    """

    problem: Any
    q_ini: np.ndarray
    space: PathSpace
    payload: Any
    search: SearchSettings

    def tracker(self, trajectory: EeTrajectory) -> TrajectoryTracker:
        """Tracker of the waypoint task ``trajectory`` from ``q_ini``."""
        if isinstance(self.problem, tuple):
            system, task, limits = self.problem
            return TrajectoryTracker(system, dataclasses.replace(
                task, q_ini=np.array(self.q_ini, dtype=float), ee_trajectory=trajectory), limits)
        return self.problem.with_task(ee_trajectory=trajectory).tracker(self.q_ini)

    def __call__(self, x: np.ndarray) -> CandidateScore:
        traj = self.space.trajectory(x)
        r = evaluate_mlcc(self.tracker(traj), self.payload, self.search, complete_motion=False)
        return CandidateScore(fitness_of(r, traj.duration), float(r.lambda_max),
                              bool(r.competent), int(r.evaluations))


@dataclass
class TrajectoryOptimizationResult:
    """The optimized path, its MLCC, and the straight line's for comparison."""

    trajectory: EeTrajectory
    x_best: np.ndarray
    duration: float
    # None (all three) when a cancel or the deadline stopped their final evaluation
    mlcc: MlccResult | None              # of ``trajectory`` (with the capacity breakdown)
    straight: MlccResult | None          # the straight line at the task's own timing
    straight_same_duration: MlccResult | None   # the straight line at ``duration``
    evaluations: int                     # candidates scored
    tracking_runs: int                   # tracking runs of their MLCC searches
    history: list[float] = field(default_factory=list)   # best lambda_max per generation
    wall_time: float = 0.0
    canceled: bool = False
    settings: TrajectorySearch = field(default_factory=TrajectorySearch)

    @property
    def gain(self) -> float:
        """lambda_max over the straight line's (inf when that is 0)."""
        if self.mlcc is None or self.straight is None:
            return math.nan
        base = self.straight.lambda_max
        return self.mlcc.lambda_max / base if base > 0 else math.inf


ProgressCallback = Callable[[int, float, float], Any]    # (evaluations, best lambda, elapsed)


def _cma_search(dim: int, st: TrajectorySearch, mapper: Callable[[list], list],
                callback: Callable[[float], bool]) -> None:
    """CMA-ES (``cma``) over [-1, 1]^dim until ``budget`` candidates or ``callback`` says stop."""
    import cma  # optional at import time of the package

    rng = np.random.default_rng(st.seed)
    # A private generator, not numpy's global state (concurrent runs in one process).
    opts = {'bounds': [-1.0, 1.0], 'seed': math.nan, 'verbose': -9,
            'maxfevals': st.budget, 'randn': lambda *shape: rng.standard_normal(shape),
            'tolfun': 1e-12, 'tolflatfitness': 10**6, 'tolstagnation': 10**6}
    if st.population:
        opts['popsize'] = int(st.population)
    es = cma.CMAEvolutionStrategy(np.zeros(dim), st.sigma0, opts)
    done = 1                             # the straight line, scored before
    while done < st.budget:
        xs = es.ask()[:st.budget - done]
        f = mapper(xs)
        done += len(xs)
        if len(xs) < es.popsize:            # the budget's last, partial generation
            callback(min(f))
            break
        es.tell(xs, f)
        if callback(min(f)) or es.stop():
            break


@dataclass
class _Scoreboard:
    """Scores generations on an executor; keeps the best candidate (first of equals wins).

    Which of equals wins does not depend on the engine: results come back in item order.
    """

    fit: CandidateFitness
    executor: Executor
    cancel: Callable[[], bool] | None
    x: np.ndarray
    f: float = math.inf
    evals: int = 0
    runs: int = 0
    history: list[float] = field(default_factory=list)

    def score(self, xs: list) -> list[float]:
        xs = [np.clip(np.asarray(x, dtype=float), -1.0, 1.0) for x in xs]
        scores = self.executor.map(self.fit, xs, self.cancel)
        for x, sc in zip(xs, scores, strict=True):
            self.evals += 1
            self.runs += sc.runs
            if sc.fitness < self.f:
                self.f, self.x = sc.fitness, x.copy()
        return [sc.fitness for sc in scores]

    @property
    def lam(self) -> float:
        """Best lambda_max so far (0 while every candidate was incompetent)."""
        return max(-self.f, 0.0) if math.isfinite(self.f) else 0.0


def _search(board: _Scoreboard, space: PathSpace, st: TrajectorySearch,
            after_generation: Callable[[float], bool]) -> bool:
    """Straight line first, then CMA-ES or PSO; True when canceled."""
    dim = space.dimension
    try:
        # The straight line at the shortest duration is scored first: the result is never
        # worse than it (ties keep it), and CMA-ES starts its mean there.
        straight_x = np.zeros(dim)
        if space.free_duration:
            straight_x[-1] = -1.0
        board.score([straight_x])
        if st.method == 'cma':
            _cma_search(dim, st, board.score, after_generation)
        else:
            pop = int(st.population) or 10
            gens = max(1, (st.budget - 1) // pop)     # whole generations after the straight line
            ps = PsoSettings(particles=pop, generations=gens, seed=int(st.seed))
            particle_swarm(board.fit, -np.ones(dim), np.ones(dim), ps,
                           map_fn=lambda _fn, xs: board.score(xs),
                           callback=lambda *_a: after_generation(0.0))
    except EvaluationCanceled:
        return True
    return False


def optimize_trajectory(problem: Any, q_ini: np.ndarray, space: PathSpace, payload: Any,
                        search: SearchSettings | None = None,
                        settings: TrajectorySearch | None = None,
                        executor: Executor | None = None,
                        callback: ProgressCallback | None = None,
                        cancel: Callable[[], bool] | None = None,
                        near_singular: float = DEFAULT_NEAR_SINGULAR
                        ) -> TrajectoryOptimizationResult:
    """Maximize lambda_max over the free paths of ``space`` from ``q_ini`` (module docstring).

    ``problem``: as for :class:`CandidateFitness`.  ``executor.map`` scores each generation
    (serial by default); the result does not depend on it.  ``callback(evaluations,
    best_lambda, elapsed)`` after each generation may return True to stop; ``cancel()`` is polled
    between candidates (stop within one evaluation, best so far returned, ``canceled``) and
    by every run of the final evaluations (``optimization.stopping``: after a stop they get a
    short grace; when that does not suffice the MLCC fields are None).
    """
    t0 = time.perf_counter()
    st = (settings or TrajectorySearch()).validated()
    space = space.validated()
    search = (search or SearchSettings()).validated()
    fit = CandidateFitness(problem, np.array(q_ini, dtype=float), space, payload, search)
    board = _Scoreboard(fit, executor or SerialExecutor(), cancel, np.zeros(space.dimension))

    def after_generation(_f: float) -> bool:
        board.history.append(board.lam)
        return bool(callback(board.evals, board.lam, time.perf_counter() - t0)) if callback \
            else False

    canceled = _search(board, space, st, after_generation)
    traj = space.trajectory(board.x)
    duration = traj.duration
    stop = final_cancel(cancel, canceled)

    def capacity(tracker: TrajectoryTracker) -> MlccResult:
        if canceled:            # after a stop: the MLCC alone fits the grace, the breakdown not
            return evaluate_mlcc(tracker, payload, search, cancel=stop)
        return evaluate_capacity(tracker, payload, search, near_singular, stop)
    try:
        finals = (capacity(fit.tracker(traj)), capacity(_straight_tracker(fit, space, None)),
                  capacity(_straight_tracker(fit, space, duration)))
    except RunCanceled:                 # the cancel or deadline: the path without its MLCCs
        finals, canceled = (None, None, None), True
    return TrajectoryOptimizationResult(
        trajectory=traj, x_best=board.x, duration=duration, mlcc=finals[0],
        straight=finals[1], straight_same_duration=finals[2],
        evaluations=board.evals, tracking_runs=board.runs, history=board.history,
        wall_time=time.perf_counter() - t0, canceled=canceled, settings=st)


def _straight_tracker(fit: CandidateFitness, space: PathSpace, duration: float | None
                      ) -> TrajectoryTracker:
    """The straight line (``x = 0``) at ``duration`` (None: ``space.duration_min``)."""
    d = space.duration_min if duration is None else duration
    fixed = dataclasses.replace(space, duration_min=d, duration_max=d)
    return fit.tracker(fixed.trajectory(np.zeros(fixed.dimension)))


DEVIATION_SHARE = 0.5      # default max_deviation: this share of the start-goal distance


def space_for_task(system: Any, task: TrackingTask, duration_max: float | None = None,
                   max_deviation: float | None = None, **kwargs: Any) -> PathSpace:
    """The path space of a straight-line ``task`` (start: FK of q_ini; goal: ee_pose_des).

    Its duration is the lower bound, its trapezoid the shape; ``max_deviation`` (m, None: half
    the start-goal distance, which scales with the robot); ``kwargs`` set the other fields.
    """
    if task.ee_trajectory is not None:
        raise TaskError('task.ee_trajectory: a point-to-point task is needed (start and goal '
                        'poses); give ee_pose_des, not a waypoint trajectory')
    start = system.ee_pose(system.configuration(task.q_ini, task.base_pose_ini))
    t = float(task.total_time)
    frac = min(max(task.accel_time / t, 1e-6), 0.5)
    if max_deviation is None:
        max_deviation = DEVIATION_SHARE * float(np.linalg.norm(
            task.ee_pose_des.translation - start.translation))
    kw = {'accel_fraction': frac, 'max_deviation': max_deviation, **kwargs}
    return PathSpace(start, task.ee_pose_des, t, t if duration_max is None else duration_max,
                     task.dt, **kw).validated()


def gain_table(rows: Sequence[tuple[str, TrajectoryOptimizationResult]]) -> str:
    """Markdown table of straight vs optimized lambda_max and binding families."""
    lines = ['| case | straight lambda_max (binding) | same duration, straight | optimized '
             'lambda_max (binding) | duration | gain | candidates | wall |',
             '|---|---|---|---|---|---|---|---|']
    for name, r in rows:
        def cell(m: MlccResult) -> str:
            return f'{m.lambda_max:.4f} ({m.binding.kind_name})'
        lines.append(f'| {name} | {cell(r.straight)} | {cell(r.straight_same_duration)} | '
                     f'{cell(r.mlcc)} | {r.duration:.1f} s | {r.gain:.2f}x | {r.evaluations} | '
                     f'{r.wall_time:.0f} s |')
    return '\n'.join(lines)
