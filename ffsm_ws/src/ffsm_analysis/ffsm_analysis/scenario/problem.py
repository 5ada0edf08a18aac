"""One analysis problem: the system's source and every task, payload, limit and search setting.

A :class:`Problem` is what the initial-configuration optimization (Section 4) and the capacity
sweeps (Section 5) hand to every worker: small and picklable (the system itself is rebuilt once
per worker process and thread from ``source``, see
:func:`ffsm_analysis.scenario.parallel.cached_scenario`).
It is the single place where a mapping of overrides (``task_overrides``: TrackingTask fields,
``ee_pose_ini`` as the IK target of Eq. 22, and the core objects ``payload``, ``limits``,
``search``) is split, validated and resolved against the scenario's defaults.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.poses import pose_from_vector
from ffsm_analysis.motion.ik import IkResult, solve_initial_configuration
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.parallel import cached_scenario, scenario_key

CORE_KEYS = ('payload', 'limits', 'search')
POSE_KEYS = ('ee_pose_ini', 'ee_pose_des', 'base_pose_ini')


def _pose(value: Any) -> pin.SE3:
    return value if hasattr(value, 'homogeneous') else pose_from_vector(value)


@dataclass
class Problem:
    """System source (scenario name/path, ScenarioSource, or an in-process Scenario) + settings.

    ``task``: TrackingTask keyword fields other than ``q_ini`` (poses as pin.SE3);
    ``ik_target``: x_e_ini of the IK (None: the scenario's); ``payload``/``limits``/``search``:
    None means the scenario's.
    """

    source: Any
    task: dict[str, Any] = field(default_factory=dict)
    ik_target: pin.SE3 | None = None
    payload: Any = None
    limits: Any = None
    search: Any = None

    @classmethod
    def from_overrides(cls, source: Any, overrides: Mapping[str, Any] | None = None) -> Problem:
        """Split a ``task_overrides`` mapping (pose vectors allowed) into a problem."""
        o = dict(overrides or {})
        core = {k: o.pop(k, None) for k in CORE_KEYS}
        for key in POSE_KEYS:
            if key in o:
                o[key] = _pose(o[key])
        target = o.pop('ee_pose_ini', None)
        src = source if hasattr(source, 'system') else scenario_key(source)
        return cls(src, o, target, **core)

    # --- resolution against the scenario ----------------------------------------------------
    def scenario(self) -> Any:
        """This thread's Scenario for ``source`` (the object itself when given in-process)."""
        return self.source if hasattr(self.source, 'system') else cached_scenario(self.source)

    def resolved(self) -> tuple[Any, Any, Any]:
        """Payload, limits and search settings in force."""
        sc = self.scenario()
        return (self.payload or sc.payload, self.limits or sc.limits, self.search or sc.search)

    def trajectory(self) -> Any:
        """The waypoint trajectory in force (None: the straight line)."""
        if 'ee_trajectory' in self.task:
            return self.task['ee_trajectory']
        return self.scenario().ee_trajectory

    def target(self) -> pin.SE3:
        """IK target x_e_ini (default: the first waypoint of a trajectory, else the scenario's)."""
        if self.ik_target is not None:
            return self.ik_target
        traj = self.trajectory()
        return traj.pose(0) if traj is not None else self.scenario().ee_pose_ini

    def base_pose(self) -> pin.SE3:
        """Initial base pose x_b_ini."""
        return self.task.get('base_pose_ini', self.scenario().base_pose_ini)

    def tracker(self, q_ini: np.ndarray) -> TrajectoryTracker:
        """Tracker of the task from ``q_ini`` with the limits in force."""
        sc = self.scenario()
        return TrajectoryTracker(sc.system, sc.task(np.asarray(q_ini, dtype=float), **self.task),
                                 self.resolved()[1])

    def validate(self) -> Problem:
        """Reject bad task fields here rather than in every worker (``ValueError``).

        A waypoint trajectory must start at the IK target x_e_ini (the pose of every q_ini the
        IK returns); its other checks run on the tracker of a neutral configuration.
        """
        sysm = self.scenario().system
        traj = self.trajectory()
        if traj is not None:
            traj.validated().check_start(self.target(), 'the IK target (ee_pose_ini)')
        try:
            sc = self.scenario()
            q = np.clip(np.zeros(sysm.n), sysm.q_min, sysm.q_max)
            task = sc.task(q, **self.task)
            if traj is not None:
                start = sysm.ee_pose(sysm.configuration(q, task.base_pose_ini))
                task.ee_trajectory = replace(traj, positions=traj.positions.copy(),
                                             rotations=traj.rotations.copy())
                task.ee_trajectory.positions[0] = start.translation
                task.ee_trajectory.rotations[0] = start.rotation
            TrajectoryTracker(sysm, task, self.resolved()[1])
        except TypeError as exc:
            raise ValueError(f'task_overrides: {exc}') from exc
        return self

    def solve_seed(self, q_r: np.ndarray) -> tuple[IkResult, TrajectoryTracker | None]:
        """IK from seed q_r to x_e_ini (Eq. 22) and, on success, the tracker from q_ini."""
        sc = self.scenario()
        ik = solve_initial_configuration(
            sc.system, self.target(), np.asarray(q_r, dtype=float), base=self.base_pose(),
            tolerance=float(sc.ik.get('tolerance', 1e-3)),
            max_iterations=int(sc.ik.get('max_iterations', 100)))
        return ik, (self.tracker(ik.q) if ik.success else None)
