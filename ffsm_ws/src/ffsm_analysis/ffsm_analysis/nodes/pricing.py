"""Prices of requests, measured on the node's machine, and the stop at twice the price (#31, R2).

Every request is priced before any work starts: its worst-case tracking runs (``bounds``'
``search_runs`` / ``capacity_runs``) times what one run of its length costs on its path.  The
cost per run and per sample of each path (compiled kernel, Python loop, null-space schemes,
wheels) is measured by the node at start-up on its own scenario
(:func:`ffsm_analysis.motion.calibration.calibrate`, the fastest of a few short runs) and
multiplied by :data:`SAFETY`; constants written for one machine underpriced another 1.7-25x.

The price is also the request's wall-clock stop: a request still running at :data:`STOP_FACTOR`
x its price (or at the node's ``max_service_seconds`` / ``max_job_seconds``, whichever comes
first) is stopped with a message saying so.  So no accepted request runs longer than twice its
price, whatever the load of the machine.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
import time
from typing import Any

from ffsm_analysis.motion import kernel
from ffsm_analysis.motion.calibration import PATHS, PathCost, calibrate
from ffsm_analysis.nodes import Deadline
from ffsm_analysis.nodes.bounds import BoundError, RequestBounds

SAFETY = 3.0          # price = SAFETY x the measured minimum CPU time (a loaded machine: 3 jobs
                      # on 2 cores measured wall = 3x CPU; a dearer variant)
STOP_FACTOR = 2.0     # an accepted request still running at STOP_FACTOR x its price is stopped
Work = Sequence[tuple[int, int]]       # (runs, samples per run) pairs


class PriceDeadline(Deadline):
    """The stop of one request: ``STOP_FACTOR`` x its price, at most the node's bound."""

    def __init__(self, price: float, bound: float, parameter: str, stop: Any = None,
                 also: Any = None) -> None:
        self.price = float(price)
        self.by_price = STOP_FACTOR * self.price < float(bound)
        super().__init__(min(STOP_FACTOR * self.price, float(bound)), parameter, stop, also)

    def message(self) -> str:
        """Why the work stopped (the price, or the node bound, or a cancel)."""
        if self.expired and self.by_price:
            return (f'deadline: stopped after {self.seconds:.3g} s, {STOP_FACTOR:g}x its price '
                    f'of {self.price:.3g} s measured on this machine (node parameter '
                    f'{self.parameter} bounds the price)')
        return super().message()


class Pricing:
    """Per-path :class:`~ffsm_analysis.motion.calibration.PathCost` (safety factor included)."""

    def __init__(self, costs: dict[str, PathCost], measured_in: float = 0.0,
                 job_overhead: float = 0.0) -> None:
        missing = [p for p in PATHS if p not in costs]
        if missing:
            raise ValueError(f'pricing: no cost for the paths {missing}')
        self.costs = dict(costs)
        self.measured_in = float(measured_in)      # s the calibration took
        # s a job's worker process needs before its first evaluation (start, imports, the
        # scenario built again from its source): part of every job's price
        self.job_overhead = float(job_overhead)

    @classmethod
    def measured(cls, scenario: Any, repeats: int = 2, safety: float = SAFETY,
                 source: Any = None) -> Pricing:
        """Calibrate on ``scenario``'s system, default task and limits (a node's start-up).

        With the node's ``source`` (a :class:`~ffsm_analysis.scenario.config.ScenarioSource`)
        the worker start is measured too: a fresh interpreter importing the job modules, and
        the scenario built from the source, times ``safety``.
        """
        t0 = time.perf_counter()
        raw = calibrate(scenario.system, scenario.task(), scenario.limits, repeats)
        overhead = safety * worker_start_seconds(source) if source is not None else 0.0
        return cls({p: c.scaled(safety) for p, c in raw.items()}, time.perf_counter() - t0,
                   overhead)

    def summary(self) -> str:
        """One line for the node's log."""
        return ', '.join(f'{p} {c.per_sample * 1e6:.1f} us/sample + {c.per_run * 1e3:.2f} ms/run'
                         for p, c in self.costs.items())

    # --- which path -----------------------------------------------------------------------
    @staticmethod
    def _with_wheels(path: str, base_control: str) -> str:
        if str(base_control or 'free_floating') == 'free_floating':
            return path
        return 'wheels_nullspace' if path == 'nullspace' else 'wheels'

    def task_path(self, mode: int, feedback_gain: float, momentum: Any, redundancy: str,
                  limits: Any, base_control: str = 'free_floating') -> str:
        """The path of a task's runs (before any tracker exists)."""
        return self._with_wheels(kernel.cost_path(mode, feedback_gain, momentum, redundancy,
                                                  limits, base_control), base_control)

    def tracker_path(self, tracker: Any) -> str:
        """The path of an existing tracker's runs."""
        return self._with_wheels(kernel.tracker_cost_path(tracker),
                                 str(getattr(tracker.base_control, 'mode', 'free_floating')))

    def problem_path(self, problem: Any) -> str:
        """The path of a job :class:`~ffsm_analysis.scenario.problem.Problem`'s runs."""
        t = problem.task
        return self.task_path(int(t.mode or 1), float(t.feedback_gain or 0.0), t.momentum,
                              t.redundancy or 'min_norm', problem.limits,
                              getattr(t.base_control, 'mode', t.base_control) or 'free_floating')

    # --- prices ---------------------------------------------------------------------------
    def seconds(self, work: Iterable[tuple[int, int]], path: str) -> float:
        """Price (s) of ``work``, (runs, samples) pairs, on ``path``."""
        cost = self.costs[path]
        return sum(cost.seconds(r, s) for r, s in work)

    def price(self, bounds: RequestBounds, work: Work, path: str, what: str,
              bound: str) -> float:
        """Price of ``work``; refused (naming request, price and bound) when over ``bound``."""
        seconds = self.seconds(work, path) + (self.job_overhead if bound == 'max_job_seconds'
                                              else 0.0)
        runs = sum(int(r) for r, _ in work)
        samples = max((int(s) for _, s in work), default=0)
        limit = getattr(bounds, bound)
        if seconds > limit:
            raise BoundError(f'{what}: predicted {seconds:.3g} s of tracking ({runs} runs x '
                             f'up to {samples} samples on the {path} path, priced on this '
                             f'machine) exceeds the bound {limit:g} s (node parameter {bound})')
        return seconds

    def deadline(self, bounds: RequestBounds, price: float, bound: str, stop: Any = None,
                 also: Any = None) -> PriceDeadline:
        """The stop of a request priced ``price``: STOP_FACTOR x price, at most ``bound``."""
        return PriceDeadline(price, getattr(bounds, bound), bound, stop, also)


def worker_start_seconds(source: Any) -> float:
    """Wall time a worker needs before its first evaluation, measured here (s).

    A fresh interpreter that imports what a job worker imports, plus building the scenario from
    ``source`` in this process (what each worker does once).
    """
    import subprocess
    import sys

    t0 = time.perf_counter()
    subprocess.run([sys.executable, '-c', 'import ffsm_analysis.scenario.parallel, '
                    'ffsm_analysis.optimization.initial_configuration, '
                    'ffsm_analysis.capacity.breakdown'], check=False, timeout=120,
                   capture_output=True)
    t1 = time.perf_counter()
    source.load()
    return (t1 - t0) + (time.perf_counter() - t1)


def fixed(per_sample: dict[str, float], per_run: float = 0.0) -> Pricing:
    """A :class:`Pricing` of given costs (tests, or an operator who wants constants)."""
    return Pricing({p: PathCost(per_run, per_sample.get(p, max(per_sample.values())))
                    for p in PATHS})
