"""The three tracking types of Section 3 as objects that build the rows of Eq. 10.

Each mode gives, at sample i, the matrix ``A`` and right-hand side ``b`` of ``A qdot = b``:

* mode 1 (:class:`PoseTracking`): ``A = J*``, ``b = xdot_d`` (+ ``K e`` with a feedback gain);
* modes 2 and 3 (:class:`PositionAndBaseAttitude`): ``A = [J*_v; R_b J_bm,w]`` (``J*_w`` when
  the orientation is tracked), ``b = [v_d + K e_p; w_b,d + K e_b]`` with ``w_b,d = 0`` (mode 2)
  or the attitude profile's rate (mode 3).

A non-zero initial momentum adds a drift twist to the base (Eqs. 1-2); :meth:`drift_rows` is
the part of ``b`` it produces.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
import pinocchio as pin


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
