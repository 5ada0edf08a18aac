"""Constraint limits of Eqs. 17-19 and the boundary tolerances of Eq. 21."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
import math

import numpy as np


class ConstraintKind(IntEnum):
    """Constraint families, numbered as in ``ffsm_msgs/BindingConstraint``."""

    NONE = 0
    JOINT_RATE = 1
    JOINT_ANGLE = 2
    BASE_ATTITUDE = 3
    JOINT_TORQUE = 4
    SINGULARITY = 5


class LimitsError(ValueError):
    """Invalid limits; the message names the field."""


def _vec(value: object, n: int, name: str, positive: bool = False,
         unbounded: bool = False) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1 and n > 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,):
        raise LimitsError(f'limits.{name}: expected {n} values, got {arr.size}')
    if np.any(np.isnan(arr)) or (not unbounded and not np.all(np.isfinite(arr))):
        raise LimitsError(f'limits.{name}: must be finite')
    if positive and np.any(arr <= 0.0):
        raise LimitsError(f'limits.{name}: must be > 0')
    return arr


@dataclass
class ConstraintLimits:
    """Per-joint limits (rad, rad/s, N m), base attitude limit per Euler axis (rad), Eq. 21 tols.

    Eq. 18 allows an asymmetric torque range [tau_min, tau_max]; Eq. 17 bounds |alpha_b|, |beta_b|,
    |gamma_b| separately.  Joint limits may be infinite (unbounded: continuous joints, URDF
    placeholders); the nodes require finite rate and torque limits for an analysis.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    qdot_max: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    base_attitude_max: np.ndarray
    tol_q: np.ndarray
    tol_qdot: np.ndarray
    tol_tau: np.ndarray
    tol_base_attitude: np.ndarray

    def validated(self, n: int) -> ConstraintLimits:
        """Return a copy with every array checked and broadcast to ``n`` joints."""
        out = ConstraintLimits(
            q_min=_vec(self.q_min, n, 'q_min', unbounded=True),
            q_max=_vec(self.q_max, n, 'q_max', unbounded=True),
            qdot_max=_vec(self.qdot_max, n, 'qdot_max', positive=True, unbounded=True),
            tau_min=_vec(self.tau_min, n, 'tau_min', unbounded=True),
            tau_max=_vec(self.tau_max, n, 'tau_max', unbounded=True),
            base_attitude_max=_vec(self.base_attitude_max, 3, 'base_attitude_max', True),
            tol_q=_vec(self.tol_q, n, 'tol_q', True),
            tol_qdot=_vec(self.tol_qdot, n, 'tol_qdot', True),
            tol_tau=_vec(self.tol_tau, n, 'tol_tau', True),
            tol_base_attitude=_vec(self.tol_base_attitude, 3, 'tol_base_attitude', True))
        if np.any(np.isinf(out.q_min) & (out.q_min > 0)) or np.any(
                np.isinf(out.q_max) & (out.q_max < 0)) or np.any(
                np.isposinf(out.tau_min)) or np.any(np.isneginf(out.tau_max)):
            raise LimitsError('limits: an infinite limit must point outwards (-inf lower, '
                              '+inf upper)')
        if np.any(out.q_min >= out.q_max):
            raise LimitsError('limits.q_min: must be < limits.q_max for every joint')
        if np.any(out.tau_min >= out.tau_max):
            raise LimitsError('limits.tau_min: must be < limits.tau_max for every joint')
        return out

    @classmethod
    def paper(cls, n: int = 7) -> ConstraintLimits:
        """Section 5.2: +-180 deg, 1 deg/s, +-500 N m, 5 deg per axis; Eq. 21 tolerances."""
        d = math.radians
        return cls(q_min=np.full(n, -math.pi), q_max=np.full(n, math.pi),
                   qdot_max=np.full(n, d(1.0)), tau_min=np.full(n, -500.0),
                   tau_max=np.full(n, 500.0), base_attitude_max=np.full(3, d(5.0)),
                   tol_q=np.full(n, d(5.0)), tol_qdot=np.full(n, d(0.1)),
                   tol_tau=np.full(n, 5.0), tol_base_attitude=np.full(3, d(0.02)))
