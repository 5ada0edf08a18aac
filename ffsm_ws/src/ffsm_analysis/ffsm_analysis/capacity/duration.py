"""Payload versus duration: the MLCC of one path at other timings (issue #21, item 1).

A task's geometric path is fixed; its timing is scaled uniformly, ``t -> s t`` (the straight
line's trapezoid keeps its shape, ``accel_time`` and ``decel_time`` scale with ``total_time``;
waypoint times scale and their velocities divide by ``s``).  Joint rates then scale by ``1/s``
and the finite-difference accelerations by ``1/s^2``, so the rate and torque families allow more
payload the slower the motion.

With zero momentum the base attitude and the joint path are a function of the path alone, not of
its timing: ``qdot = A^+ b`` and every redundancy scheme of :mod:`ffsm_analysis.motion.redundancy`
are
homogeneous of degree 1 in ``b`` (minimum norm, and minimizers of quadratic or max-norm
objectives over the null space), so a scaled timing with the control period scaled alike gives
the same samples ``q_k``, ``Phi_b(t_k)`` to rounding (``test_duration.py``).  An attitude-bound
task therefore needs another *path*, a rate- or torque-bound one another *timing*.
(Closed-loop rows, ``K > 0``, break the invariance: the correction ``K e`` does not scale.)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import dataclasses
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING, Any

from ffsm_analysis.capacity.breakdown import DEFAULT_NEAR_SINGULAR, evaluate_capacity
from ffsm_analysis.capacity.mlcc import MlccResult, SearchSettings
from ffsm_analysis.motion.tracking import TrackingTask, TrajectoryTracker
from ffsm_analysis.motion.trajectory import EeTrajectory, TaskError

if TYPE_CHECKING:
    from ffsm_analysis.model.free_floating import FreeFloatingManipulator
    from ffsm_analysis.model.payload import Payload
    from ffsm_analysis.motion.constraints import ConstraintLimits


def time_scaled(task: TrackingTask, duration: float) -> TrackingTask:
    """``task`` with its timing scaled uniformly to ``duration`` seconds (same path)."""
    if not (math.isfinite(duration) and duration > 0.0):
        raise TaskError(f'duration: must be finite and > 0 s, got {duration}')
    s = duration / task.duration
    if task.ee_trajectory is not None:
        t = task.ee_trajectory
        scaled = EeTrajectory(t.times[0] + (t.times - t.times[0]) * s, t.positions, t.rotations,
                              None if t.velocities is None else t.velocities / s)
        return dataclasses.replace(task, ee_trajectory=scaled.validated())
    return dataclasses.replace(task, total_time=float(duration), accel_time=task.accel_time * s,
                               decel_time=task.decel_time * s)


MIN_STEPS = 10     # control periods a timed motion needs (below: the discretization, not the arm)


def on_control_grid(duration: float, dt: float) -> float:
    """``duration`` rounded to a whole number of control periods, at least :data:`MIN_STEPS`.

    A run of a few samples says nothing about the arm: the trapezoid's first Euler step has zero
    rate, so a 2-sample run never moves and violates nothing (it would be "feasible" for any
    payload).  Such durations are refused (``TaskError`` naming the duration).
    """
    steps = round(duration / dt)
    if steps < MIN_STEPS:
        raise TaskError(f'duration: {duration:g} s is {steps} control periods of {dt:g} s; at '
                        f'least {MIN_STEPS} are needed to resolve the motion')
    return steps * dt


@dataclass(frozen=True)
class DurationCapacity:
    """The MLCC (with its capacity breakdown) of the task timed to ``duration`` seconds."""

    duration: float
    result: MlccResult


def capacity_vs_duration(system: FreeFloatingManipulator, task: TrackingTask,
                         limits: ConstraintLimits, payload: Payload,
                         durations: Sequence[float], search: SearchSettings | None = None,
                         near_singular: float = DEFAULT_NEAR_SINGULAR,
                         cancel: Callable[[], bool] | None = None) -> list[DurationCapacity]:
    """lambda_max and the per-family limits of ``task`` at each duration (uniform scaling).

    Each duration is rounded to the control grid (:func:`on_control_grid`).
    """
    out = []
    for d in durations:
        dur = on_control_grid(float(d), task.dt)
        tr = TrajectoryTracker(system, time_scaled(task, dur), limits)
        out.append(DurationCapacity(dur, evaluate_capacity(tr, payload, search, near_singular,
                                                           cancel)))
    return out


@dataclass(frozen=True)
class MinimumDuration:
    """Shortest uniform timing of the path that carries coefficient ``lam``.

    ``duration`` is None when even ``t_max`` is infeasible; ``binding`` then names what fails
    there (a duration-independent family, such as the base attitude, needs another path).
    ``evaluations``: tracking runs used by the bisection.  ``at_lower_bound``: the given
    lower end ``t_min`` is itself feasible, so ``duration`` is that bound, not a minimum found
    (a shorter timing may carry it too: lower ``t_min``); ``note`` says so for people.
    """

    lam: float
    duration: float | None
    evaluations: int
    binding: Any = None
    at_lower_bound: bool = False

    @property
    def note(self) -> str:
        """'' or why ``duration`` is not a minimum found by the bisection."""
        if self.at_lower_bound:
            return (f'the lower bound {self.duration:g} s is itself feasible: the minimum '
                    'duration may be shorter (lower the bound to find it)')
        return ''


def minimum_duration(system: FreeFloatingManipulator, task: TrackingTask,
                     limits: ConstraintLimits, payload: Payload, lam: float,
                     t_min: float, t_max: float,
                     cancel: Callable[[], bool] | None = None) -> MinimumDuration:
    """Bisection on the duration, on the control grid, for the shortest feasible timing.

    Feasibility is assumed monotone in the duration between ``t_min`` and ``t_max`` (slower
    is never worse: rates scale by 1/s, accelerations by 1/s^2, the attitude not at all); each
    candidate is an ordinary tracking run of the scaled task, all constraints checked.
    """
    if not (0.0 < t_min < t_max and math.isfinite(t_max)):
        raise TaskError(f'duration bounds: need 0 < t_min < t_max, got {t_min}, {t_max}')
    dt = task.dt
    runs = 0

    def run(duration: float) -> Any:
        nonlocal runs
        runs += 1
        tr = TrajectoryTracker(system, time_scaled(task, duration), limits)
        return tr.simulate(payload, lam, early_exit=True, cancel=cancel)

    hi = on_control_grid(t_max, dt)
    top = run(hi)
    if not top.feasible:
        return MinimumDuration(lam, None, runs, top.violation)
    lo = on_control_grid(t_min, dt)
    if run(lo).feasible:
        return MinimumDuration(lam, lo, runs, at_lower_bound=True)
    while hi - lo > dt * 1.5:                # lo infeasible, hi feasible, both on the grid
        mid = on_control_grid(0.5 * (lo + hi), dt)
        if mid in (lo, hi):
            break
        if run(mid).feasible:
            hi = mid
        else:
            lo = mid
    return MinimumDuration(lam, hi, runs)
