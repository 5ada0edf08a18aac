"""One analysis problem: the system's source and every task, IK, payload, limit and search setting.

A :class:`Problem` is the currency of the core: the MLCC and feasibility trackers, the
constraint curves and inertia sensitivity (Figures 10-13), the configuration sweeps (Section 5),
the initial-configuration optimization (Section 4), the atlas and the trajectory optimization
all take one.  It is frozen, typed and validated at construction (errors name the field), and
small and picklable: workers receive it and rebuild the system once per process and thread from
``source`` (:func:`ffsm_analysis.scenario.parallel.cached_scenario`).  ``None`` in any part means
the
scenario's default.

Builders: ``Problem(scenario)`` (the scenario's YAML defaults), :meth:`Problem.of` (typed
parts), the node request layer (:mod:`ffsm_analysis.nodes.requests`) and, for the CLIs and
YAML-like mappings, :meth:`Problem.from_overrides` (a flat mapping of TrackingTask fields,
``ee_pose_ini`` and the core objects ``payload``, ``limits``, ``search``, ``ik``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ffsm_analysis.capacity.mlcc import SearchSettings
from ffsm_analysis.model.errors import InputError
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.model.poses import pose_from_vector
from ffsm_analysis.motion.attitude_control import BaseControl
from ffsm_analysis.motion.constraints import ConstraintLimits
from ffsm_analysis.motion.ik import IkResult, IkSettings, solve_initial_configuration
from ffsm_analysis.motion.tracking import TrackingMode, TrajectoryTracker
from ffsm_analysis.motion.tracking_modes import MODES, as_mode
from ffsm_analysis.motion.trajectory import EeTrajectory
from ffsm_analysis.scenario.parallel import cached_scenario, scenario_key

if TYPE_CHECKING:
    from ffsm_analysis.motion.tracking import TrackingTask
    from ffsm_analysis.scenario.config import Scenario, ScenarioSource

    ScenarioLike = str | ScenarioSource | Scenario

CORE_KEYS = ('payload', 'limits', 'search', 'ik')
POSE_KEYS = ('ee_pose_des', 'base_pose_ini')
_CORE_TYPES = {'payload': Payload, 'limits': ConstraintLimits, 'search': SearchSettings,
               'ik': IkSettings}


class ProblemError(InputError):
    """A problem field is invalid; the message names it."""


def _pose(value: Any, name: str) -> pin.SE3:
    if isinstance(value, pin.SE3):
        return value
    try:
        return pose_from_vector(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as exc:
        raise ProblemError(f'{name}: expected a pin.SE3 or a pose vector [x, y, z, phi_1, '
                           f'phi_2, phi_3], got {value!r}') from exc


def _array(value: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f'{name}: expected numbers, got {value!r}') from exc
    if a.shape != shape:
        raise ProblemError(f'{name}: expected shape {shape}, got {a.shape}')
    return a


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool):
        raise ProblemError(f'{name}: expected a number, got {value!r}')
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f'{name}: expected a number, got {value!r}') from exc


@dataclass(frozen=True, eq=False)
class TaskSpec:
    """TrackingTask fields other than ``q_ini`` (SI units, radians); None: the scenario's.

    ``straight_line``: the straight line to ``ee_pose_des`` even where the scenario's default
    task is a waypoint trajectory (``ee_trajectory`` must then be None).  Types are normalized
    here (poses may be given as pose vectors); the physical checks (positive times, gains,
    a reachable path) are the tracker's, run once by :meth:`Problem.validate`.
    """

    ee_pose_des: pin.SE3 | None = None
    base_pose_ini: pin.SE3 | None = None
    total_time: float | None = None
    accel_time: float | None = None
    decel_time: float | None = None
    dt: float | None = None
    mode: TrackingMode | int | None = None       # a registered mode number
    base_attitude_final: np.ndarray | None = None
    feedback_gain: float | None = None
    tracked: str | None = None
    momentum: np.ndarray | None = None
    ee_trajectory: EeTrajectory | None = None
    redundancy: str | None = None
    redundancy_gain: float | None = None
    base_control: BaseControl | str | None = None
    straight_line: bool = False

    def __post_init__(self) -> None:
        fix = {}
        for name in POSE_KEYS:
            if getattr(self, name) is not None:
                fix[name] = _pose(getattr(self, name), f'task.{name}')
        for name in ('total_time', 'accel_time', 'decel_time', 'dt', 'feedback_gain',
                     'redundancy_gain'):
            if getattr(self, name) is not None:
                fix[name] = _number(getattr(self, name), f'task.{name}')
        if self.mode is not None:
            try:            # any registered mode (register_mode), not only the paper's three
                fix['mode'] = as_mode(int(self.mode))
            except (TypeError, ValueError) as exc:
                raise ProblemError(f'task.mode: unknown tracking mode {self.mode!r} (expected '
                                   f'one of {sorted(MODES)})') from exc
        if self.momentum is not None:
            fix['momentum'] = _array(self.momentum, 'task.momentum', (6,))
        if self.base_attitude_final is not None:
            fix['base_attitude_final'] = _array(self.base_attitude_final,
                                                'task.base_attitude_final', (3, 3))
        for name, kind in (('tracked', str), ('redundancy', str),
                           ('ee_trajectory', EeTrajectory), ('base_control', (BaseControl, str))):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise ProblemError(f'task.{name}: expected {getattr(kind, "__name__", kind)}, '
                                   f'got {type(value).__name__}')
        if self.straight_line and self.ee_trajectory is not None:
            raise ProblemError('task.straight_line: exclusive with task.ee_trajectory')
        for k, v in fix.items():
            object.__setattr__(self, k, v)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The TrackingTask field names a spec may set."""
        return tuple(f.name for f in fields(cls) if f.name != 'straight_line')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> TaskSpec:
        """From TrackingTask keyword fields (``ee_trajectory: None`` = the straight line)."""
        kw = dict(values)
        unknown = sorted(set(kw) - set(cls.names()))
        if unknown:
            raise ProblemError(f'task.{unknown[0]}: not a task field (known: '
                               f'{", ".join(cls.names())})')
        if 'ee_trajectory' in kw and kw['ee_trajectory'] is None:
            kw['straight_line'] = True
        return cls(**kw)

    def kwargs(self) -> dict[str, Any]:
        """The fields set, as ``Scenario.task`` keywords (the straight line as no trajectory)."""
        out = {k: getattr(self, k) for k in self.names() if getattr(self, k) is not None}
        if self.straight_line:
            out['ee_trajectory'] = None
        return out


@dataclass(frozen=True, eq=False)
class Problem:
    """System source + task spec, IK target and settings, payload, limits, search settings.

    ``source``: a scenario name/path or :class:`~ffsm_analysis.scenario.config.ScenarioSource`
    (normalized to its cache key), or an in-process Scenario; ``ik_target``: x_e_ini of the IK
    (Eq. 22; None: the first waypoint, else the scenario's).  Other parts None: the scenario's.
    """

    source: ScenarioLike
    task: TaskSpec = field(default_factory=TaskSpec)
    ik_target: pin.SE3 | None = None
    ik: IkSettings | None = None
    payload: Payload | None = None
    limits: ConstraintLimits | None = None
    search: SearchSettings | None = None

    def __post_init__(self) -> None:
        if not hasattr(self.source, 'system'):
            object.__setattr__(self, 'source', scenario_key(self.source))
        if not isinstance(self.task, TaskSpec):
            raise ProblemError(f'task: expected a TaskSpec, got {type(self.task).__name__}')
        if self.ik_target is not None:
            object.__setattr__(self, 'ik_target', _pose(self.ik_target, 'ee_pose_ini'))
        for name, kind in _CORE_TYPES.items():
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise ProblemError(f'{name}: expected {kind.__name__}, got '
                                   f'{type(value).__name__}')

    # --- builders ------------------------------------------------------------------------------
    @classmethod
    def of(cls, source: ScenarioLike, **parts: Any) -> Problem:
        """A problem of ``source``; ``task`` may be a TaskSpec or a mapping of task fields."""
        task = parts.pop('task', None)
        if task is not None and not isinstance(task, TaskSpec):
            task = TaskSpec.from_mapping(task)
        return cls(source, task or TaskSpec(), **parts)

    @classmethod
    def from_overrides(cls, source: ScenarioLike,
                       overrides: Mapping[str, Any] | None = None) -> Problem:
        """Request-layer convenience: split one flat mapping (pose vectors allowed).

        Keys: TrackingTask fields, ``ee_pose_ini`` (the IK target) and ``payload``, ``limits``,
        ``search``, ``ik``; the inverse of :meth:`overrides`.
        """
        o = dict(overrides or {})
        core = {k: o.pop(k, None) for k in CORE_KEYS}
        target = o.pop('ee_pose_ini', None)
        return cls(source, TaskSpec.from_mapping(o), target, **core)

    def overrides(self) -> dict[str, Any]:
        """The flat mapping of what this problem sets (stored with results; the atlas hash)."""
        out = self.task.kwargs()
        if self.ik_target is not None:
            out['ee_pose_ini'] = self.ik_target
        out.update({k: getattr(self, k) for k in CORE_KEYS if getattr(self, k) is not None})
        return out

    def with_task(self, **values: Any) -> Problem:
        """This problem with some task fields replaced (``ee_trajectory=None``: straight line)."""
        if 'ee_trajectory' in values and 'straight_line' not in values:
            values['straight_line'] = values['ee_trajectory'] is None
        return replace(self, task=replace(self.task, **values))

    def label(self) -> str:
        """The source as text (an in-process Scenario: its name), as results record it."""
        return str(self.source.name if hasattr(self.source, 'system') else self.source)

    # --- resolution against the scenario --------------------------------------------------------
    def scenario(self) -> Scenario:
        """This thread's Scenario for ``source`` (the object itself when given in-process)."""
        return self.source if hasattr(self.source, 'system') else cached_scenario(self.source)

    def resolved(self) -> tuple[Payload, ConstraintLimits, SearchSettings]:
        """Payload, limits and search settings in force."""
        sc = self.scenario()
        return (self.payload or sc.payload, self.limits or sc.limits, self.search or sc.search)

    def ik_settings(self) -> IkSettings:
        """IK tolerance and iteration cap in force."""
        return self.ik or self.scenario().ik

    def trajectory(self) -> EeTrajectory | None:
        """The waypoint trajectory in force (None: the straight line)."""
        if self.task.ee_trajectory is not None or self.task.straight_line:
            return self.task.ee_trajectory
        return self.scenario().ee_trajectory

    def target(self) -> pin.SE3:
        """IK target x_e_ini (default: the first waypoint of a trajectory, else the scenario's)."""
        if self.ik_target is not None:
            return self.ik_target
        traj = self.trajectory()
        return traj.pose(0) if traj is not None else self.scenario().ee_pose_ini

    def base_pose(self) -> pin.SE3:
        """Initial base pose x_b_ini."""
        if self.task.base_pose_ini is not None:
            return self.task.base_pose_ini
        return self.scenario().base_pose_ini

    def task_of(self, q_ini: np.ndarray) -> TrackingTask:
        """The TrackingTask from ``q_ini`` (scenario defaults where the spec is None)."""
        return self.scenario().task(np.asarray(q_ini, dtype=float), **self.task.kwargs())

    def tracker(self, q_ini: np.ndarray) -> TrajectoryTracker:
        """Tracker of the task from ``q_ini`` with the limits in force."""
        return TrajectoryTracker(self.scenario().system, self.task_of(q_ini), self.resolved()[1])

    def validate(self) -> Problem:
        """Reject bad task fields here rather than in every worker (``ValueError``).

        A waypoint trajectory must start at the IK target x_e_ini (the pose of every q_ini the
        IK returns); its other checks run on the tracker of a neutral configuration.
        """
        sysm = self.scenario().system
        traj = self.trajectory()
        if traj is not None:
            traj.validated().check_start(self.target(), 'the IK target (ee_pose_ini)')
        q = np.clip(np.zeros(sysm.n), sysm.q_min, sysm.q_max)
        task = self.task_of(q)
        if traj is not None:
            start = sysm.ee_pose(sysm.configuration(q, task.base_pose_ini))
            task.ee_trajectory = replace(traj, positions=traj.positions.copy(),
                                         rotations=traj.rotations.copy())
            task.ee_trajectory.positions[0] = start.translation
            task.ee_trajectory.rotations[0] = start.rotation
        TrajectoryTracker(sysm, task, self.resolved()[1])
        return self

    def solve_seed(self, q_r: np.ndarray) -> tuple[IkResult, TrajectoryTracker | None]:
        """IK from seed q_r to x_e_ini (Eq. 22) and, on success, the tracker from q_ini."""
        ik = self.ik_settings()
        res = solve_initial_configuration(
            self.scenario().system, self.target(), np.asarray(q_r, dtype=float),
            base=self.base_pose(), tolerance=ik.tolerance, max_iterations=ik.max_iterations)
        return res, (self.tracker(res.q) if res.success else None)


def as_problem(problem_or_scenario: Problem | ScenarioLike) -> Problem:
    """``problem_or_scenario`` itself when a Problem, else the scenario's default problem."""
    if isinstance(problem_or_scenario, Problem):
        return problem_or_scenario
    return Problem(problem_or_scenario)
