"""Constraints of the MLCC (Eqs. 17-19), their Eq. 21 tolerances, and the optional extra kinds.

:class:`ConstraintLimits` holds the limit data; :meth:`ConstraintLimits.families` turns it into one
object per constraint family, in the order a sample is checked (Section 3.3 (4): J* -> qdot -> q
-> Phi_b -> tau, then the optional base angular rate and end-effector tracking error).  Everything
that reads constraints -- the block checker of a tracking run, margins, the Eq. 21 boundary test,
the binding constraint, message and YAML conversion -- loops over these objects, so a new family
is one class plus its limit fields.

A family constrains one *quantity* of the motion, a (k, m) series (joint rates, joint angles,
base Euler angles, ...), either two-sided (``lo <= x <= hi``, :class:`RangeConstraint`) or on its
magnitude (``|x| <= max``, :class:`MagnitudeConstraint`).  Quantities sampled after the step
(``q_{j+1}``, ``Phi_b(t_{j+1})``) have ``after_step = True``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
import math
from typing import Any, ClassVar

import numpy as np

AXIS_NAMES = ('alpha_b (z)', 'beta_b (y)', 'gamma_b (x)')
EE_ERROR_NAMES = ('position', 'orientation')
WHEEL_AXIS_NAMES = ('x_b', 'y_b', 'z_b')      # base-frame axes of the wheel (CMG) array


class ConstraintKind(IntEnum):
    """Constraint families, numbered as in ``ffsm_msgs/BindingConstraint``."""

    NONE = 0
    JOINT_RATE = 1
    JOINT_ANGLE = 2
    BASE_ATTITUDE = 3
    JOINT_TORQUE = 4
    SINGULARITY = 5
    BASE_RATE = 6
    EE_TRACKING_ERROR = 7
    WHEEL_MOMENTUM = 8
    WHEEL_TORQUE = 9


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


def _off_or_positive(value: object, name: str) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise LimitsError(f'limits.{name}: must be finite and >= 0 (0 = off), got {v}')
    return v


def _axis_limits(value: object, name: str) -> np.ndarray:
    """Per-base-axis device limit: empty (off) or 3 values > 0 (inf: that axis unbounded)."""
    arr = np.atleast_1d(np.asarray(value if value is not None else (), dtype=float)).ravel()
    if arr.size == 0:
        return np.zeros(0)
    if arr.size == 1:
        arr = np.full(3, float(arr[0]))
    if arr.shape != (3,):
        raise LimitsError(f'limits.{name}: expected 3 values (base axes x, y, z) or none (off), '
                          f'got {arr.size}')
    if np.any(np.isnan(arr)) or np.any(arr <= 0.0):
        raise LimitsError(f'limits.{name}: must be > 0 per axis (inf: unbounded), got '
                          f'{arr.tolist()}')
    return arr


def _tolerance(tol: object, limit: float, name: str) -> float:
    """Eq. 21 tolerance of an optional kind: given (> 0), or 1 % of the limit when 0."""
    t = float(tol)
    if not math.isfinite(t) or t < 0.0:
        raise LimitsError(f'limits.{name}: must be finite and >= 0 (0 = 1 % of the limit)')
    return t if t > 0.0 else 0.01 * limit


@dataclass
class ConstraintLimits:
    """Per-joint limits (rad, rad/s, N m), base attitude limit per Euler axis (rad), Eq. 21 tols.

    Eq. 18 allows an asymmetric torque range [tau_min, tau_max]; Eq. 17 bounds |alpha_b|, |beta_b|,
    |gamma_b| separately.  Joint limits may be infinite (unbounded: continuous joints, URDF
    placeholders); the nodes require finite rate and torque limits for an analysis.

    Beyond the paper, off (0) by default: ``base_rate_max`` bounds the magnitude of the base
    angular velocity |w_b| (rad/s; spacecraft bound their attitude rate), ``ee_position_error_max``
    (m) and ``ee_orientation_error_max`` (rad) the end-effector deviation from the desired path
    (open-loop tracking drifts).  Their Eq. 21 tolerances default (0) to 1 % of the limit.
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
    base_rate_max: float = 0.0
    ee_position_error_max: float = 0.0
    ee_orientation_error_max: float = 0.0
    tol_base_rate: float = 0.0
    tol_ee_position: float = 0.0
    tol_ee_orientation: float = 0.0
    # Issue #22: the base's wheel (CMG) array, per base axis; empty = off.  Eq. 21 tolerance:
    # 1 % of each axis' limit.
    wheel_momentum_max: Any = ()      # |h_w,i| <= max_i (N m s), h_w in the base frame
    wheel_torque_max: Any = ()        # |dh_w,i/dt| <= max_i (N m), derivative in the base frame

    def validated(self, n: int) -> ConstraintLimits:
        """Return a copy with every array checked and broadcast to ``n`` joints."""
        rate = _off_or_positive(self.base_rate_max, 'base_rate_max')
        e_p = _off_or_positive(self.ee_position_error_max, 'ee_position_error_max')
        e_r = _off_or_positive(self.ee_orientation_error_max, 'ee_orientation_error_max')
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
            tol_base_attitude=_vec(self.tol_base_attitude, 3, 'tol_base_attitude', True),
            base_rate_max=rate, ee_position_error_max=e_p, ee_orientation_error_max=e_r,
            tol_base_rate=_tolerance(self.tol_base_rate, rate, 'tol_base_rate'),
            tol_ee_position=_tolerance(self.tol_ee_position, e_p, 'tol_ee_position'),
            tol_ee_orientation=_tolerance(self.tol_ee_orientation, e_r, 'tol_ee_orientation'),
            wheel_momentum_max=_axis_limits(self.wheel_momentum_max, 'wheel_momentum_max'),
            wheel_torque_max=_axis_limits(self.wheel_torque_max, 'wheel_torque_max'))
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

    def families(self) -> list[Constraint]:
        """The active constraint families in the paper's checking order (then the extras)."""
        out: list[Constraint] = [
            JointRate(self.qdot_max, self.tol_qdot),
            JointAngle(self.q_min, self.q_max, self.tol_q),
            BaseAttitude(self.base_attitude_max, self.tol_base_attitude),
            JointTorque(self.tau_min, self.tau_max, self.tol_tau)]
        if self.base_rate_max > 0.0:
            out.append(BaseRate(np.array([self.base_rate_max]), np.array([self.tol_base_rate])))
        if self.ee_position_error_max > 0.0 or self.ee_orientation_error_max > 0.0:
            on = np.array([self.ee_position_error_max, self.ee_orientation_error_max]) > 0.0
            lim = np.where(on, [self.ee_position_error_max, self.ee_orientation_error_max],
                           math.inf)                         # an off half has no limit
            tol = np.where(on, [self.tol_ee_position, self.tol_ee_orientation], 1.0)
            out.append(EeTrackingError(lim, tol))
        for cls, lim in ((WheelMomentum, self.wheel_momentum_max),
                         (WheelTorque, self.wheel_torque_max)):
            lim = np.asarray(lim, dtype=float)
            if lim.size:
                out.append(cls(lim, np.where(np.isfinite(lim), 0.01 * lim, 1.0)))
        return out

    @property
    def needs_ee_error(self) -> bool:
        """The end-effector tracking-error constraint is on (the run computes the error)."""
        return self.ee_position_error_max > 0.0 or self.ee_orientation_error_max > 0.0

    @classmethod
    def paper(cls, n: int = 7) -> ConstraintLimits:
        """Section 5.2: +-180 deg, 1 deg/s, +-500 N m, 5 deg per axis; Eq. 21 tolerances."""
        d = math.radians
        return cls(q_min=np.full(n, -math.pi), q_max=np.full(n, math.pi),
                   qdot_max=np.full(n, d(1.0)), tau_min=np.full(n, -500.0),
                   tau_max=np.full(n, 500.0), base_attitude_max=np.full(3, d(5.0)),
                   tol_q=np.full(n, d(5.0)), tol_qdot=np.full(n, d(0.1)),
                   tol_tau=np.full(n, 5.0), tol_base_attitude=np.full(3, d(0.02)))


@dataclass
class Violation:
    """The first violated constraint: kind, joint/axis index, time (s), value and limit (SI)."""

    kind: ConstraintKind
    index: int
    time: float
    value: float
    limit: float

    def describe(self, joint_names: list[str]) -> str:
        """Human-readable one-liner."""
        name = index_name(self.kind, self.index, joint_names) or '-'
        return (f'{self.kind.name.lower()} {name} at t = {self.time:.1f} s: value {self.value:.6g}'
                f' vs limit {self.limit:.6g}')


class Constraint:
    """One constraint family: limit data, Eq. 21 tolerance and the checks over a series.

    ``quantity`` names the (k, m) series it reads from a motion or a block of samples
    (:meth:`ffsm_analysis.motion.tracking.TrackingResult.series`); ``name`` is the family's name in
    messages (``ConstraintMargins``) and YAML.
    """

    kind: ClassVar[ConstraintKind]
    name: ClassVar[str]
    quantity: ClassVar[str]
    after_step: ClassVar[bool] = False          # sampled at t_{j+1} (q, Phi_b) rather than t_j
    labels: ClassVar[tuple[str, ...] | None] = None   # index names (None: the joint names)

    tol: np.ndarray

    def excess(self, x: np.ndarray) -> np.ndarray:
        """(r, m) value beyond the limit (> 0: violated) of the samples ``x``."""
        raise NotImplementedError

    def margin(self, x: np.ndarray) -> np.ndarray:
        """(m,) ``limit - peak`` over the samples ``x`` (negative: violated; inf: no limit)."""
        raise NotImplementedError

    def violation(self, x_row: np.ndarray, index: int, time: float) -> Violation:
        """The violation of constraint ``index`` by the sample ``x_row``."""
        raise NotImplementedError

    def peak(self, x: np.ndarray, times: np.ndarray, index: int) -> tuple[float, float, float]:
        """``(time, value, limit)`` of constraint ``index``'s worst sample."""
        raise NotImplementedError

    def near_boundary(self, x: np.ndarray) -> np.ndarray:
        """(m,) Eq. 21 (set S_2): within the tolerance of the boundary."""
        return np.abs(self.margin(x)) <= self.tol


@dataclass
class MagnitudeConstraint(Constraint):
    """``|x_i| <= limit_i`` (Eqs. 17 and 19 form)."""

    limit: np.ndarray
    tol: np.ndarray

    def excess(self, x: np.ndarray) -> np.ndarray:
        return np.abs(x) - self.limit

    def margin(self, x: np.ndarray) -> np.ndarray:
        return self.limit - np.abs(x).max(0)

    def violation(self, x_row: np.ndarray, index: int, time: float) -> Violation:
        return Violation(self.kind, index, time, float(abs(x_row[index])),
                         float(self.limit[index]))

    def peak(self, x: np.ndarray, times: np.ndarray, index: int) -> tuple[float, float, float]:
        series = np.abs(x[:, index])
        k = int(np.argmax(series))
        return float(times[k]), float(series[k]), float(self.limit[index])


@dataclass
class RangeConstraint(Constraint):
    """``lo_i <= x_i <= hi_i`` (Eqs. 18 and 19 form)."""

    lo: np.ndarray
    hi: np.ndarray
    tol: np.ndarray

    def excess(self, x: np.ndarray) -> np.ndarray:
        return np.maximum(x - self.hi, self.lo - x)

    def margin(self, x: np.ndarray) -> np.ndarray:
        return np.minimum(x.min(0) - self.lo, self.hi - x.max(0))

    def violation(self, x_row: np.ndarray, index: int, time: float) -> Violation:
        val = float(x_row[index])
        return Violation(self.kind, index, time, val,
                         float(self.hi[index] if val > self.hi[index] else self.lo[index]))

    def peak(self, x: np.ndarray, times: np.ndarray, index: int) -> tuple[float, float, float]:
        lo, hi = x[:, index] - self.lo[index], self.hi[index] - x[:, index]
        k = int(np.argmin(np.minimum(lo, hi)))
        limit = self.hi[index] if hi[k] <= lo[k] else self.lo[index]
        return float(times[k]), float(x[k, index]), float(limit)


class JointRate(MagnitudeConstraint):
    """Eq. 19: |qdot_i| <= qdot_max_i (rad/s)."""

    kind = ConstraintKind.JOINT_RATE
    name = 'joint_rate'
    quantity = 'qdot'


class JointAngle(RangeConstraint):
    """Eq. 19: q_min_i <= q_i <= q_max_i (rad), checked on q_{j+1}."""

    kind = ConstraintKind.JOINT_ANGLE
    name = 'joint_angle'
    quantity = 'q'
    after_step = True


class BaseAttitude(MagnitudeConstraint):
    """Eq. 17: |alpha_b|, |beta_b|, |gamma_b| <= limit per axis (rad), on Phi_b(t_{j+1})."""

    kind = ConstraintKind.BASE_ATTITUDE
    name = 'base_attitude'
    quantity = 'euler'
    after_step = True
    labels = AXIS_NAMES


class JointTorque(RangeConstraint):
    """Eq. 18: tau_min_i <= tau_i <= tau_max_i (N m)."""

    kind = ConstraintKind.JOINT_TORQUE
    name = 'joint_torque'
    quantity = 'tau'


class BaseRate(MagnitudeConstraint):
    """|w_b| <= base_rate_max (rad/s): magnitude of the base angular velocity (Eq. 12)."""

    kind = ConstraintKind.BASE_RATE
    name = 'base_rate'
    quantity = 'base_rate'
    labels = ('|w_b|',)


class EeTrackingError(MagnitudeConstraint):
    """End-effector deviation from the desired path: |e_p| <= max (m), |e_r| <= max (rad)."""

    kind = ConstraintKind.EE_TRACKING_ERROR
    name = 'ee_tracking_error'
    quantity = 'ee_error'
    labels = EE_ERROR_NAMES


class WheelMomentum(MagnitudeConstraint):
    """|h_w,i| <= h_max,i (N m s): momentum stored in the wheels, base-frame axes (issue #22)."""

    kind = ConstraintKind.WHEEL_MOMENTUM
    name = 'wheel_momentum'
    quantity = 'wheel_momentum'
    labels = WHEEL_AXIS_NAMES


class WheelTorque(MagnitudeConstraint):
    """|dh_w,i/dt| <= tau_w_max,i (N m): the wheels' torque, base-frame axes (issue #22)."""

    kind = ConstraintKind.WHEEL_TORQUE
    name = 'wheel_torque'
    quantity = 'wheel_torque'
    labels = WHEEL_AXIS_NAMES


FAMILY_CLASSES: tuple[type[Constraint], ...] = (JointRate, JointAngle, BaseAttitude, JointTorque,
                                                BaseRate, EeTrackingError, WheelMomentum,
                                                WheelTorque)
_BY_KIND = {c.kind: c for c in FAMILY_CLASSES}


def index_name(kind: ConstraintKind | int, index: int, joint_names: list[str]) -> str:
    """Name of constraint ``index`` of family ``kind``: a joint, an Euler axis, ...; '' if none."""
    cls = _BY_KIND.get(ConstraintKind(int(kind)))
    if cls is None or index < 0:
        return ''
    labels: Any = cls.labels if cls.labels is not None else joint_names
    return str(labels[index]) if index < len(labels) else ''


def family_of(families: list[Constraint], kind: ConstraintKind) -> Constraint | None:
    """The family of ``kind`` among ``families`` (None when it is not active)."""
    return next((f for f in families if f.kind == kind), None)
