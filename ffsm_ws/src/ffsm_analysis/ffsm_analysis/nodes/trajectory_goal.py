"""``OptimizeTrajectory`` goals and results <-> the core's trajectory optimization (no rclpy).

Every field is validated and bounded (``RequestError`` names it); zeros and empty fields take the
defaults documented in ``OptimizeTrajectory.action``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Any

from trajectory_msgs.msg import MultiDOFJointTrajectory

from ffsm_analysis.capacity.duration import MIN_STEPS
from ffsm_analysis.capacity.mlcc import SearchSettings
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.constraints import ConstraintLimits
from ffsm_analysis.motion.tracking import TrackingTask
from ffsm_analysis.motion.trajectory import EeTrajectory, TaskError
from ffsm_analysis.nodes import constraint_msgs as cm
from ffsm_analysis.nodes import conversions as cv
from ffsm_analysis.nodes import requests as rq
from ffsm_analysis.nodes.bounds import RequestBounds, capacity_runs, search_runs
from ffsm_analysis.optimization.trajectory_optimization import (
    METHODS,
    PathSpace,
    TrajectoryOptimizationResult,
    TrajectorySearch,
    space_for_task,
)
from ffsm_analysis.scenario.config import Scenario
from ffsm_analysis.scenario.problem import Problem

END_EFFECTOR = 'end_effector'
DEFAULTS = {'budget': 600, 'seed': 1, 'harmonics': 2, 'knots': 21}


def trajectory_to_msg(traj: EeTrajectory) -> MultiDOFJointTrajectory:
    """EeTrajectory -> ``TaskDefinition.ee_trajectory`` form (inertial poses and twists)."""
    return cv.trajectory_to_msg(traj, END_EFFECTOR)


def round_trip(traj: EeTrajectory) -> EeTrajectory:
    """The trajectory as a client reads it back from the message (ns times, quaternions)."""
    out = rq.trajectory_from_msg(trajectory_to_msg(traj))
    assert out is not None
    return out


@dataclass(frozen=True)
class TrajectoryGoal:
    """A parsed goal: the point-to-point task and what the optimizer needs."""

    task: TrackingTask
    payload: Payload
    limits: ConstraintLimits
    search: SearchSettings
    space: PathSpace
    settings: TrajectorySearch

    def task_fields(self) -> dict[str, Any]:
        """TrackingTask fields other than ``q_ini`` (a worker's ``Problem.task``)."""
        return {f.name: getattr(self.task, f.name) for f in dataclasses.fields(TrackingTask)
                if f.name != 'q_ini'}

    def problem(self, source: Any) -> Problem:
        """The Problem the workers score candidates of (system rebuilt from ``source``)."""
        return Problem.of(source, task=self.task_fields(), payload=self.payload,
                          limits=self.limits, search=self.search)


def _positive(value: float, field: str, default: float | None = None) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise cv.RequestError(f'{field}: must be finite and >= 0, got {v}')
    return v if v > 0.0 or default is None else float(default)


def parse_goal(goal: Any, scenario: Scenario, bounds: RequestBounds) -> TrajectoryGoal:
    """Goal -> TrajectoryGoal (raises ``RequestError`` naming the field)."""
    if len(goal.task.ee_trajectory.points):
        raise cv.RequestError('task.ee_trajectory: must be empty: the path from the start to '
                              'the goal pose is what optimize_trajectory chooses')
    limits = cv.require_bounded(cm.limits_from_msgs(goal.limits, scenario),
                                scenario.system.joint_names)
    task = rq.task_from_msg(goal.task, scenario, bounds, limits)
    payload = rq.payload_from_msgs(goal.payload, scenario, bounds)
    search = rq.search_from_msgs(goal.search, scenario, bounds)
    try:
        payload.check_up_to(search.lambda_upper)
    except ValueError as exc:
        raise cv.RequestError(str(exc)) from exc
    d_min = _positive(goal.duration_min, 'duration_min', task.total_time)
    d_max = _positive(goal.duration_max, 'duration_max', d_min)
    if d_max < d_min:
        raise cv.RequestError(f'duration_max: {d_max:g} s is below duration_min {d_min:g} s')
    for name, d in (('duration_min', d_min), ('duration_max', d_max)):
        if round(d / task.dt) < MIN_STEPS:        # every candidate would be refused
            raise cv.RequestError(f'{name}: {d:g} s is shorter than {MIN_STEPS} control '
                                  f'periods of {task.dt:g} s (too short to resolve the motion)')
    bounds.samples(d_max, task.dt)
    method = str(goal.method) or 'cma'
    if method not in METHODS:
        raise cv.RequestError(f'method: one of {list(METHODS)}, got {method!r}')
    budget = bounds.count(int(goal.budget) or DEFAULTS['budget'], 'budget',
                          'max_trajectory_evaluations')
    population = bounds.count(int(goal.population), 'population', 'max_particles')
    try:
        settings = TrajectorySearch(method=method, budget=budget,
                                    seed=int(goal.seed) or DEFAULTS['seed'],
                                    population=population).validated()
        task = dataclasses.replace(task, total_time=d_min, accel_time=task.accel_time
                                   * d_min / task.total_time, decel_time=task.decel_time
                                   * d_min / task.total_time)
        space = space_for_task(
            scenario.system, task, d_max,
            harmonics=int(goal.harmonics) or DEFAULTS['harmonics'],
            max_deviation=_positive(goal.max_deviation, 'max_deviation') or None,
            max_rotation_deviation=_positive(goal.max_rotation_deviation,
                                             'max_rotation_deviation'),
            knots=bounds.count(int(goal.knots) or DEFAULTS['knots'], 'knots',
                               'max_trajectory_points'))
    except (TaskError, ValueError) as exc:
        raise cv.RequestError(str(exc)) from exc
    return TrajectoryGoal(task, payload, limits, search, space, settings)


def goal_runs(g: TrajectoryGoal) -> tuple[int, int]:
    """Worst-case tracking runs and samples per run of a goal (for the effort budget)."""
    st = g.search
    per = search_runs(st.initial_step, st.max_refinements, st.lambda_upper)
    # the four final evaluations: the optimum, the two straight lines, the optimum as read back
    final = 4 * capacity_runs(st.initial_step, st.max_refinements, st.lambda_upper,
                              len(g.limits.families()))
    samples = int(round(g.space.duration_max / g.task.dt)) + 1
    return g.settings.budget * per + final, samples


def result_to_msg(res: TrajectoryOptimizationResult, out: Any) -> Any:
    """Fill the scalar and array fields of an ``OptimizeTrajectory.Result``."""
    out.duration = float(res.duration)
    out.gain = float(res.gain) if math.isfinite(res.gain) else 0.0
    out.path_coefficients = [float(v) for v in res.x_best]
    out.best_lambda_history = [float(v) for v in res.history]
    out.evaluations = int(res.evaluations)
    out.tracking_runs = int(res.tracking_runs)
    out.canceled = bool(res.canceled)
    out.wall_time = cv.sec_to_duration(res.wall_time)
    return out
