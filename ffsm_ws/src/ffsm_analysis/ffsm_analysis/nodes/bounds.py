"""Upper bounds on the work one request may ask for (sizes, iterations, tolerance floors).

Requests come from other machines on the ROS graph and are untrusted: every size or effort field
is bounded here, and only the operator (node parameters ``max_*`` / ``min_*``) may widen a bound.
The numerical core itself is unbounded; the nodes apply :class:`RequestBounds` to each request
before any work starts, and a violation is a ``ValueError`` naming the field and the bound.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
import os
from typing import Any

from ffsm_analysis.model.errors import InputError

# Predicted cost of one tracking sample (s) per path, for the effort budget (issue #25, N3).
# Measured on an idle 2-core AMD EPYC (README "Benchmarks"): compiled kernel 3.6-4.0 us, Python
# loop 20-25 us, Python loop with a null-space redundancy scheme 60-90 us; the model takes about
# 2.5x that, so that a request predicted within budget also finishes within it on a busy machine.
SAMPLE_COST_S = {'kernel': 1e-5, 'python': 6e-5, 'nullspace': 2.5e-4}


def sample_cost(path: str) -> float:
    """Predicted seconds per tracking sample on ``path`` (``SAMPLE_COST_S`` key)."""
    return SAMPLE_COST_S[path]


def search_runs(initial_step: float, max_refinements: int, lambda_upper: float) -> int:
    """Worst-case tracking runs of one repeated line search (see :meth:`RequestBounds.search`)."""
    return math.ceil(lambda_upper / initial_step) + 1 + 2 * max_refinements


def capacity_runs(initial_step: float, max_refinements: int, lambda_upper: float,
                  families: int) -> int:
    """Worst-case runs of an MLCC with its capacity breakdown (``capacity.evaluate_capacity``).

    The MLCC search, then one complete run per distinct coefficient of the per-family searches
    (a shared coarse descent plus ``2 max_refinements`` per family and the singularity), plus
    the run just above lambda_max.
    """
    coarse = math.ceil(lambda_upper / initial_step) + 1
    return (search_runs(initial_step, max_refinements, lambda_upper) + coarse
            + 2 * max_refinements * (families + 1) + 1
            + families)                 # a complete run above each limit (singularity check)


class BoundError(InputError):
    """A request asks for more than the operator allows; the message names field and bound."""


def default_workers() -> int:
    """Cores available to this process (the default bound on ``pso.workers``)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@dataclass
class RequestBounds:
    """Operator-set bounds; each field is a node parameter of the same name.

    The defaults keep one request to minutes on a 2-core machine: a full 100 x 100 PSO fits,
    a 1e6-particle swarm or a 1e-6 search step does not.
    """

    max_particles: int = 200
    max_generations: int = 200
    max_workers: int = 0                  # 0: the number of cores of the node's machine
    max_configurations: int = 500
    max_lambda_grid_points: int = 201
    max_ik_iterations: int = 1000
    min_ik_tolerance: float = 1e-10
    min_search_step: float = 1e-3
    max_search_refinements: int = 30
    max_search_evaluations: int = 1100    # worst case of one MLCC line search
    max_lambda_upper: float = 10.0        # search.lambda_upper / checked lambda (x nominal)
    max_durations: int = 20               # capacity_vs_duration: durations per request
    max_atlas_cells: int = 100000         # compute_atlas: goals x orientations x configurations
    max_service_seconds: float = 600.0    # predicted cost of one MLCC/feasibility/plan request
    max_job_seconds: float = 14400.0      # predicted CPU cost of one optimization or sweep
    max_task_samples: int = 20000         # total_time / control_period + 1
    max_polynomial_degree: int = 10       # payload c(lambda) polynomials
    max_trajectory_points: int = 1000     # task.ee_trajectory waypoints
    max_trajectory_evaluations: int = 5000   # optimize_trajectory: candidates (MLCC searches)
    max_time_optimal_grid_points: int = 1000   # time_optimal_timing: TOPP-RA grid points

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type == 'int' or isinstance(f.default, int):
                if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                    raise BoundError(f'{f.name}: must be an integer >= 0, got {v!r}')
            elif not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise BoundError(f'{f.name}: must be a finite number > 0, got {v!r}')
        if self.max_workers == 0:
            self.max_workers = default_workers()

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> RequestBounds:
        """Bounds from node parameters (unknown keys ignored)."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in values.items() if k in names})

    # --- checks ---------------------------------------------------------------------------
    def count(self, value: int, field: str, bound: str) -> int:
        """``value`` (a request count) must not exceed the bound ``bound``."""
        limit = getattr(self, bound)
        if value > limit:
            raise BoundError(f'{field}: {value} exceeds the bound {limit} (node parameter '
                             f'{bound})')
        return int(value)

    def floor(self, value: float, field: str, bound: str) -> float:
        """``value`` (a tolerance or step) must not be below the bound ``bound``."""
        limit = getattr(self, bound)
        if value < limit:
            raise BoundError(f'{field}: {value:g} is below the bound {limit:g} (node parameter '
                             f'{bound})')
        return float(value)

    def ceiling(self, value: float, field: str, bound: str) -> float:
        """``value`` (a payload coefficient) must not exceed the bound ``bound``."""
        limit = getattr(self, bound)
        if value > limit:
            raise BoundError(f'{field}: {value:g} exceeds the bound {limit:g} (node parameter '
                             f'{bound})')
        return float(value)

    def search(self, initial_step: float, max_refinements: int, lambda_upper: float) -> None:
        """Bound the line search: step floor, refinements and its worst-case evaluations.

        The coarse descent takes at most ``ceil(lambda_upper / step) + 1`` runs and each of the
        ``max_refinements`` halvings at most 2 (the bracket is one step of the previous level).
        """
        self.ceiling(lambda_upper, 'search.lambda_upper', 'max_lambda_upper')
        self.floor(initial_step, 'search.initial_step', 'min_search_step')
        self.count(max_refinements, 'search.max_refinements', 'max_search_refinements')
        worst = search_runs(initial_step, max_refinements, lambda_upper)
        if worst > self.max_search_evaluations:
            raise BoundError(f'search: up to {worst} tracking runs (initial_step '
                             f'{initial_step:g}, max_refinements {max_refinements}) exceed the '
                             f'bound {self.max_search_evaluations} (node parameter '
                             'max_search_evaluations)')

    def effort(self, runs: int, samples: int, path: str, what: str, bound: str) -> float:
        """Predicted seconds of ``runs`` tracking runs of ``samples`` samples on ``path``.

        Refused (naming the request, the prediction and the bound) when over the bound
        ``bound`` (``max_service_seconds`` or ``max_job_seconds``).  The per-field bounds limit
        each size; this bounds their product, the work a request actually asks for.
        """
        seconds = float(runs) * float(samples) * sample_cost(path)
        limit = getattr(self, bound)
        if seconds > limit:
            raise BoundError(f'{what}: predicted {seconds:.3g} s of tracking ({runs} runs x '
                             f'{samples} samples on the {path} path) exceeds the bound '
                             f'{limit:g} s (node parameter {bound})')
        return seconds

    def samples(self, total_time: float, dt: float) -> int:
        """Bound the number of samples of one tracking run."""
        k = int(math.floor(total_time / dt + 1e-9)) + 1
        if k > self.max_task_samples:
            raise BoundError(f'task.control_period: total_time / control_period gives {k} '
                             f'samples, more than the bound {self.max_task_samples} (node '
                             'parameter max_task_samples)')
        return k
