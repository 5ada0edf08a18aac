"""The three tracking types of Section 3 as objects that build the rows of Eq. 10.

Each mode gives, at sample i, the matrix ``A`` and right-hand side ``b`` of ``A qdot = b``:

* mode 1 (:class:`PoseTracking`): ``A = J*``, ``b = xdot_d`` (+ ``K e`` with a feedback gain);
* modes 2 and 3 (:class:`PositionAndBaseAttitude`): ``A = [J*_v; R_b J_bm,w]`` (``J*_w`` when
  the orientation is tracked), ``b = [v_d + K e_p; w_b,d + K e_b]`` with ``w_b,d = 0`` (mode 2)
  or the attitude profile's rate (mode 3).

A non-zero initial momentum adds a drift twist to the base (Eqs. 1-2); :meth:`drift_rows` is
the part of ``b`` it produces.

Modes register by number (as the redundancy schemes by name, ``redundancy.py``):
:func:`register_mode` maps a ``TaskDefinition.MODE_*`` number to a :class:`ModeRows` class whose
:meth:`ModeRows.for_task` builds it from a task; :func:`mode_rows` is the one lookup.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any

import numpy as np
import pinocchio as pin

from ffsm_analysis.motion.trajectory import TaskError, attitude_profile


class TrackingMode(IntEnum):
    """The three tracking types of Section 3 (numbers as in ``ffsm_msgs/TaskDefinition``)."""

    POSE = 1
    POSITION_FIXED_BASE_ATTITUDE = 2
    POSITION_BASE_ATTITUDE_PROFILE = 3


def _base_rotation(q: np.ndarray) -> np.ndarray:
    return pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()


class ModeRows:
    """Rows of Eq. 10 for one mode (see the module docstring)."""

    closed_loop: bool = True

    @classmethod
    def for_task(cls, mode: int, system: Any, path: Any, task: Any) -> ModeRows:
        """The rows of tracking mode ``mode`` for ``task`` (a TrackingTask) along ``path``."""
        raise NotImplementedError

    def __init__(self, system: object, path: object, gain: float) -> None:
        self.system = system
        self.path = path
        self.gain = gain
        frame = system.model.frames[system.ee_id]
        self._ee_rot = frame.placement.rotation.copy()
        self._ee_pos = frame.placement.translation.copy()

    def _ee_errors(self, i: int, data: pin.Data | None) -> tuple[np.ndarray, np.ndarray]:
        """Position error and end-effector rotation at sample i (kinematics of the last crba).

        ``data``: the ``pin.Data`` that crba filled (a run's workspace), else the system's.
        """
        omi = (self.system.data if data is None else data).oMi[self.system.last_joint]
        r_e = omi.rotation @ self._ee_rot
        e_p = self.path.position[i] - (omi.translation + omi.rotation @ self._ee_pos)
        return e_p, r_e

    def rows(self, i: int, q: np.ndarray, j_star: np.ndarray, j_bm: np.ndarray,
             data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(A, b)`` of Eq. 10 at sample i (``j_bm``: the 6 x n local base Jacobian).

        ``data``: the ``pin.Data`` of the crba at ``q`` (None: the system's own).
        """
        raise NotImplementedError

    def drift_rows(self, q: np.ndarray, ee_drift: np.ndarray,
                   v_drift: np.ndarray) -> np.ndarray:
        """Part of ``b`` produced by the momentum drift twist ``v_drift`` (base-local)."""
        raise NotImplementedError


class PoseTracking(ModeRows):
    """Mode 1: continuous end-effector pose tracking, ``A = J*`` (open loop when K = 0)."""

    def __init__(self, system: object, path: object, gain: float) -> None:
        super().__init__(system, path, gain)
        self.closed_loop = gain > 0.0

    @classmethod
    def for_task(cls, mode: int, system: Any, path: Any, task: Any) -> ModeRows:
        return cls(system, path, task.feedback_gain)

    def rows(self, i: int, q: np.ndarray, j_star: np.ndarray, j_bm: np.ndarray,
             data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:
        if not self.closed_loop:
            return j_star, self.path.velocity[i]
        e_p, r_e = self._ee_errors(i, data)
        e_r = pin.log3(self.path.rotation[i] @ r_e.T)
        return j_star, self.path.velocity[i] + self.gain * np.r_[e_p, e_r]

    def drift_rows(self, q: np.ndarray, ee_drift: np.ndarray,
                   v_drift: np.ndarray) -> np.ndarray:
        return ee_drift


class PositionAndBaseAttitude(ModeRows):
    """Modes 2/3: end-effector position (or orientation) plus the base attitude rate."""

    def __init__(self, system: object, path: object, gain: float, tracked: str,
                 base_rot: np.ndarray, base_w: np.ndarray) -> None:
        super().__init__(system, path, gain)
        self.rows_slice = slice(0, 3) if tracked == 'position' else slice(3, 6)
        self.base_rot = base_rot
        self.base_w = base_w

    @classmethod
    def for_task(cls, mode: int, system: Any, path: Any, task: Any) -> ModeRows:
        """Mode 2: the initial base attitude held; mode 3: its profile to the final one."""
        r0 = task.base_pose_ini.rotation
        if mode == TrackingMode.POSITION_BASE_ATTITUDE_PROFILE:
            if task.base_attitude_final is None:
                raise TaskError('task.base_attitude_final: required in tracking mode 3')
            base_rot, base_w = attitude_profile(
                r0, np.asarray(task.base_attitude_final), task.profile(), path.times)
        else:
            k = path.samples
            base_rot, base_w = np.broadcast_to(r0, (k, 3, 3)), np.zeros((k, 3))
        return cls(system, path, task.feedback_gain, task.tracked, base_rot, base_w)

    def rows(self, i: int, q: np.ndarray, j_star: np.ndarray, j_bm: np.ndarray,
             data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:
        e_p, r_e = self._ee_errors(i, data)
        r_b = _base_rotation(q)
        e_b = pin.log3(self.base_rot[i] @ r_b.T)
        rows = self.rows_slice
        e_x = e_p if rows.start == 0 else pin.log3(self.path.rotation[i] @ r_e.T)
        a = np.vstack((j_star[rows], r_b @ j_bm[3:]))
        return a, np.r_[self.path.velocity[i, rows] + self.gain * e_x,
                        self.base_w[i] + self.gain * e_b]

    def drift_rows(self, q: np.ndarray, ee_drift: np.ndarray,
                   v_drift: np.ndarray) -> np.ndarray:
        return np.r_[ee_drift[self.rows_slice], _base_rotation(q) @ v_drift[3:]]


MODES: dict[int, type[ModeRows]] = {}


def register_mode(number: int, cls: type[ModeRows]) -> type[ModeRows]:
    """Map tracking mode ``number`` (a ``TaskDefinition.MODE_*``, 1..255) to ``cls``."""
    if not 1 <= int(number) <= 255 or int(number) in MODES:
        raise ValueError(f'tracking mode {number}: taken or outside 1..255')
    MODES[int(number)] = cls
    return cls


for _number, _cls in ((TrackingMode.POSE, PoseTracking),
                      (TrackingMode.POSITION_FIXED_BASE_ATTITUDE, PositionAndBaseAttitude),
                      (TrackingMode.POSITION_BASE_ATTITUDE_PROFILE, PositionAndBaseAttitude)):
    register_mode(_number, _cls)


def unregister_mode(number: int) -> None:
    """Remove a mode added by :func:`register_mode` (the paper's three stay)."""
    if int(number) in tuple(TrackingMode) or int(number) not in MODES:
        raise ValueError(f'tracking mode {number}: not a registered extra mode')
    del MODES[int(number)]


def as_mode(number: int) -> int:
    """A registered mode number as a :class:`TrackingMode` when it is one (TaskError if none)."""
    if int(number) not in MODES:
        raise TaskError(f'task.tracking_mode: unknown mode {number} (one of {sorted(MODES)})')
    try:
        return TrackingMode(int(number))
    except ValueError:
        return int(number)


def mode_rows(mode: int, system: Any, path: Any, task: Any) -> ModeRows:
    """The rows of registered tracking mode ``mode`` for ``task`` (TaskError: unknown mode)."""
    return MODES[int(as_mode(mode))].for_task(int(mode), system, path, task)
