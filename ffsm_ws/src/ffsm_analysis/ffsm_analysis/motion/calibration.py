"""What one tracking run costs on this machine, per path (issue #31, R2).

The nodes price every request before any work starts (``nodes/pricing.py``); constants written
for one machine underpriced others 1.7-25x.  :func:`calibrate` measures instead: a few complete
runs of a short version of a task on each path (compiled kernel, Python loop, null-space
schemes, wheels), the fastest of ``repeats`` at two lengths, giving a fixed cost per run and a
cost per sample.  Times are CPU times of the measuring thread: a machine busy at start-up does
not inflate the prices (the node's safety factor covers a machine busy later).  Each path is
measured on its costliest variant (e.g. the Python loop over the closed-loop and
position-tracking modes).  Pure: no ROS, no global state; well under a second of CPU.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
import time
from typing import Any

import numpy as np

from ffsm_analysis.motion.attitude_control import BaseControl
from ffsm_analysis.motion.tracking import TrackingTask, TrajectoryTracker
from ffsm_analysis.motion.tracking_modes import TrackingMode

PATHS = ('kernel', 'python', 'nullspace', 'wheels', 'wheels_nullspace')
SHORT, LONG = 11, 41           # samples of the two measured lengths


@dataclass(frozen=True)
class PathCost:
    """Seconds of one run: ``per_run + samples * per_sample`` (measured minimum)."""

    per_run: float
    per_sample: float

    def seconds(self, runs: int, samples: int) -> float:
        """Seconds of ``runs`` runs of ``samples`` samples each."""
        return float(runs) * (self.per_run + float(samples) * self.per_sample)

    def scaled(self, factor: float) -> PathCost:
        """This cost times ``factor`` (a safety margin)."""
        return PathCost(self.per_run * factor, self.per_sample * factor)


def path_variants(task: TrackingTask) -> dict[str, list[dict[str, Any]]]:
    """Task overrides measured per path (the costliest of each path's variants is kept)."""
    fb = {'feedback_gain': 1.0}
    return {
        'kernel': [{}],
        'python': [fb, {**fb, 'mode': TrackingMode.POSITION_BASE_ATTITUDE_PROFILE,
                        'base_attitude_final': task.base_pose_ini.rotation.copy()}],
        'nullspace': [{**fb, 'redundancy': s} for s in ('base_reaction', 'kinetic_energy')],
        # wheels with the minimum-norm solution, and with a null-space scheme (dearer: the
        # two apart, or a plain wheel request is priced as the dearest combination, 7x its cost)
        'wheels': [{**fb, 'base_control': BaseControl('wheel_controller', 1.0, 1.0)},
                   {'base_control': BaseControl('attitude_hold')}],
        'wheels_nullspace': [{**fb, 'base_control': BaseControl('wheel_controller', 1.0, 1.0),
                              'redundancy': s} for s in ('base_reaction', 'kinetic_energy')],
    }


def _short(task: TrackingTask, samples: int) -> TrackingTask:
    """The task's straight line cut to ``samples`` samples (same timing shape, same path)."""
    t = float(task.total_time)
    return replace(task, ee_trajectory=None, dt=t / (samples - 1))


def _fastest(run: Callable[[], Any], repeats: int) -> float:
    best = float('inf')
    for _ in range(repeats):
        t0 = time.thread_time()
        run()
        best = min(best, time.thread_time() - t0)
    return best


def measure(system: Any, task: TrackingTask, limits: Any, repeats: int = 2) -> PathCost:
    """:class:`PathCost` of ``task`` (complete runs at lambda 0, fastest of ``repeats``)."""
    times = []
    for k in (SHORT, LONG):
        tracker = TrajectoryTracker(system, _short(task, k), limits)
        tracker.simulate(None, 0.0, early_exit=False)           # warm-up (workspace, caches)
        times.append(_fastest(lambda tr=tracker: tr.simulate(None, 0.0, early_exit=False),
                              repeats))
    per_sample = max((times[1] - times[0]) / (LONG - SHORT), 0.5 * times[1] / LONG)
    return PathCost(max(times[0] - SHORT * per_sample, 0.0), per_sample)


def calibrate(system: Any, task: TrackingTask, limits: Any, repeats: int = 2,
              paths: tuple[str, ...] = PATHS) -> dict[str, PathCost]:
    """Measured :class:`PathCost` of each path on ``system`` with the task's start and goal.

    ``task``: a straight-line task (a scenario's default); each variant starts from its
    ``q_ini`` with the pose-tracking, min-norm, free-floating defaults overridden as in
    :func:`path_variants`.  A variant the model cannot run (e.g. a mode its task refuses) is
    skipped; a path none of whose variants runs gets the dearest measured path's cost.
    """
    base = replace(task, mode=TrackingMode.POSE, feedback_gain=0.0, momentum=None,
                   redundancy='min_norm', base_control='free_floating', ee_trajectory=None)
    out: dict[str, PathCost] = {}
    for path, overrides in path_variants(base).items():
        if path not in paths:
            continue
        costs = []
        for kw in overrides:
            try:
                costs.append(measure(system, replace(base, **kw), limits, repeats))
            except (ValueError, ArithmeticError, np.linalg.LinAlgError):
                continue
        if costs:
            out[path] = PathCost(max(c.per_run for c in costs),
                                 max(c.per_sample for c in costs))
    if not out:
        raise ValueError('calibrate: no tracking path could be run on this task')
    dearest = max(out.values(), key=lambda c: c.per_sample)
    for path in paths:
        out.setdefault(path, dearest)
    return out
