"""The arm's reach: an upper bound of the distance from joint 1 to the end effector.

One check for every entry point (issue #35): the node's request layer refuses a goal beyond it
(``nodes/requests.py``), and the core labels a result whose path leaves it ``unreachable`` with
the distance and the reach (``capacity/mlcc.py``; atlas cells, sweeps, PSO seeds, trajectory
candidates) rather than naming whichever limit the failing tracking run hit first.

The bound is the sum of the link offsets from joint 2 on plus the end-effector frame's offset,
measured from joint 1 at the *initial* base pose: a serial-chain bound (the base moves during a
free-floating motion, so a pose beyond it is unreachable from the start, and the tracking run is
what decides: a result is labelled unreachable only when it is also infeasible without payload).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

REACH_TOLERANCE = 1.001          # relative slack of the check (rounding of the link offsets)


@dataclass(frozen=True)
class Unreachable:
    """A pose beyond the arm's reach: its distance from joint 1 and the reach (m)."""

    what: str                    # 'goal', 'task.ee_pose_ini', 'waypoint at t = 12.0 s', ...
    distance: float
    reach: float

    @property
    def message(self) -> str:
        """'goal: unreachable, 1.222 m from joint 1 but the arm reaches at most 1.148 m'."""
        return (f'{self.what}: unreachable, {self.distance:.3f} m from joint 1 but the arm '
                f'reaches at most {self.reach:.3f} m')


def arm_reach(system: Any) -> float:
    """Upper bound of the distance from joint 1 to the end effector (sum of link offsets)."""
    model = system.model
    reach = sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                for j in range(3, model.njoints))
    return reach + float(np.linalg.norm(model.frames[system.ee_id].placement.translation))


def shoulder(system: Any, base: pin.SE3) -> np.ndarray:
    """Joint 1's position in the inertial frame for the base pose ``base``."""
    return base.act(system.model.jointPlacements[2].translation)


def check_reach(system: Any, positions: np.ndarray, base: pin.SE3, what: str = 'goal',
                times: np.ndarray | None = None) -> Unreachable | None:
    """The farthest of ``positions`` ((3,) or (k, 3), inertial) beyond the reach, or None.

    With ``times`` (k,) the answer names the sample's time (``what at t = ... s``).
    """
    pts = np.atleast_2d(np.asarray(positions, dtype=float))
    dist = np.linalg.norm(pts - shoulder(system, base), axis=1)
    reach = arm_reach(system)
    k = int(np.argmax(dist))
    if not dist[k] > reach * REACH_TOLERANCE:
        return None
    if times is not None and pts.shape[0] > 1:
        what = f'{what} at t = {float(times[k]):.1f} s'
    return Unreachable(what, float(dist[k]), reach)


def path_reach(tracker: Any) -> Unreachable | None:
    """The first check of a tracker's task: its desired path against the reach."""
    path = tracker.path
    end = check_reach(tracker.system, path.position[-1], tracker.task.base_pose_ini, 'goal')
    if end is not None:
        return end
    return check_reach(tracker.system, path.position, tracker.task.base_pose_ini, 'path',
                       path.times)
