"""Base attitude control by momentum-exchange devices (reaction wheels, CMGs; issue #22).

The paper's base is free-floating (Eq. 2: ``H_b xdot_b + H_bm qdot = 0``).  A spacecraft that
holds its attitude with reaction wheels or control moment gyros stores angular momentum ``h_w``
in them; the devices are internal, so the total momentum of bodies and wheels stays constant:

    H_b v_b + H_bm qdot + [0; h_w] = h0                                   (Eq. 2 with wheels)

Frames.  Everything here is in Pinocchio's LOCAL base coordinates: ``v_b = [v; w]`` is the base
twist in the base frame (linear velocity of the base frame origin), ``H_b = M[:6, :6]`` and
``H_bm = M[:6, 6:]`` are the top rows of the joint-space inertia matrix (the system's momentum
about the base origin, base axes), and ``h_w`` is the stored angular momentum of the wheel array
*expressed in the base frame*, one component per base axis (wheel spin axes fixed in the base).
``dh_w/dt`` is its derivative in the base frame: per axis the torque the wheel motors apply to the
wheels.  The wheels' mass and their inertia rotating with the base belong to the base body; the
array is treated as momentum only (zero transverse inertia).  The torque the array exerts on the
base is then ``-(dh_w/dt + w x h_w)`` (motor reaction plus the bearings' gyroscopic torque), the
base wrench of the free-floating inverse dynamics.

Modes (``BaseControl.mode``, the scenario key ``task.base_control``):

* ``free_floating``: no wheels (h_w = 0), the paper's model (Eqs. 1-4);
* ``attitude_hold``: ideal wheels absorb exactly what keeps ``w = 0``; the base translates as the
  linear momentum requires, ``v = (P_local - H_bm[:3] qdot) / m``, and
  ``h_w = L_local - H_b[3:, :3] v - H_bm[3:] qdot``;
* ``wheel_controller``: a PD law on the base attitude error ``e = log3(R_b0^T R_b)`` (base
  frame), ``dh_w/dt = sat_tau(kp e + kd w)`` (the base receives ``-kp e - kd w``), integrated
  ``h_w(t + dt) = sat_h(h_w + dh_w/dt dt)`` per axis; the base twist follows from the momentum
  equation, ``v_b = -H_b^-1 H_bm qdot + H_b^-1 (h0_local - [0; h_w])``.  When the wheels
  saturate, the base rotates.  With zero gains it is ``free_floating``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from ffsm_analysis.motion.trajectory import TaskError

BASE_CONTROLS = ('free_floating', 'attitude_hold', 'wheel_controller')
MAX_GAIN = 1.0e15          # N m/rad, N m s/rad: a request's gains are bounded by this


class BaseControlError(TaskError):
    """Invalid base-control settings; the message names the field."""


def _saturation(value: object, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value if value is not None else (), dtype=float)).ravel()
    if arr.size == 0:
        return np.full(3, math.inf)
    if arr.size == 1:
        arr = np.full(3, float(arr[0]))
    if arr.shape != (3,) or np.any(np.isnan(arr)) or np.any(arr <= 0.0):
        raise BaseControlError(f'task.{name}: expected 3 values > 0 (base axes x, y, z; inf: '
                               f'unbounded) or none (unbounded), got {arr[:4].tolist()}'
                               + (' ...' if arr.size > 4 else ''))
    return arr


@dataclass(frozen=True, eq=False)
class BaseControl:
    """How the base attitude is controlled (module docstring); SI units, base-frame axes."""

    mode: str = 'free_floating'
    kp: float = 0.0                       # N m/rad, wheel_controller
    kd: float = 0.0                       # N m s/rad, wheel_controller
    torque_saturation: np.ndarray = field(default_factory=lambda: np.full(3, math.inf))   # N m
    momentum_saturation: np.ndarray = field(default_factory=lambda: np.full(3, math.inf))  # N m s

    def validated(self) -> BaseControl:
        """Checked copy; errors name the scenario/TaskDefinition field."""
        mode = str(self.mode or 'free_floating')
        if mode not in BASE_CONTROLS:
            raise BaseControlError(f'task.base_control: one of {list(BASE_CONTROLS)}, got '
                                   f'{mode[:40]!r}')
        gains = []
        for name, g in (('attitude_kp', self.kp), ('attitude_kd', self.kd)):
            try:
                g = float(g)
            except (TypeError, ValueError) as exc:
                raise BaseControlError(f'task.{name}: not a number ({g!r})') from exc
            if not math.isfinite(g) or g < 0.0 or g > MAX_GAIN:
                raise BaseControlError(f'task.{name}: must be finite, >= 0 and <= {MAX_GAIN:g}, '
                                       f'got {g}')
            gains.append(g)
        return BaseControl(mode, gains[0], gains[1],
                           _saturation(self.torque_saturation, 'wheel_torque_saturation'),
                           _saturation(self.momentum_saturation, 'wheel_momentum_saturation'))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BaseControl):
            return NotImplemented
        return (self.mode, self.kp, self.kd) == (other.mode, other.kp, other.kd) and all(
            np.array_equal(np.asarray(a, float), np.asarray(b, float)) for a, b in (
                (self.torque_saturation, other.torque_saturation),
                (self.momentum_saturation, other.momentum_saturation)))

    def __hash__(self) -> int:
        return hash((self.mode, self.kp, self.kd))

    @property
    def active(self) -> bool:
        """Wheels take part (anything but the paper's free-floating base)."""
        return self.mode != 'free_floating'

    @property
    def holds(self) -> bool:
        """Ideal attitude hold: ``w_b = 0`` exactly."""
        return self.mode == 'attitude_hold'

    def wheel_torque(self, error: np.ndarray, w: np.ndarray) -> np.ndarray:
        """``dh_w/dt = sat_tau(kp e + kd w)`` (N m, base frame) of the PD law."""
        tau = self.kp * np.asarray(error) + self.kd * np.asarray(w)
        return np.clip(tau, -self.torque_saturation, self.torque_saturation)

    def step(self, h_w: np.ndarray, error: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
        """``h_w(t + dt)``: the PD torque over one period, then the momentum saturation."""
        h = h_w + self.wheel_torque(error, w) * dt
        return np.clip(h, -self.momentum_saturation, self.momentum_saturation)


FREE_FLOATING = BaseControl()


def hold_base_map(m: np.ndarray, out: np.ndarray) -> None:
    """Base twist per joint rate under attitude hold, into ``out`` (6 x n, local).

    ``w = 0`` and the linear rows of the momentum equation: ``m v + H_bm[:3] qdot = 0``.
    The linear-linear block of ``H_b`` is ``m E_3`` in Pinocchio's local coordinates.
    """
    out[:3] = m[:3, 6:] / -m[0, 0]
    out[3:] = 0.0


def hold_drift(m: np.ndarray, h_local: np.ndarray) -> np.ndarray:
    """Local base twist carrying the initial momentum under attitude hold: ``[P_local / m; 0]``."""
    return np.r_[h_local[:3] / m[0, 0], np.zeros(3)]


def hold_wheel_momentum(m: np.ndarray, v: np.ndarray, h_local_ang: np.ndarray | None
                        ) -> np.ndarray:
    """``h_w = L_local - (H_b v_b + H_bm qdot)_angular``: what the held base does not take."""
    h = -(m[3:6] @ v)
    return h if h_local_ang is None else h + h_local_ang


def wheel_reaction_rows(h_w: np.ndarray, h_dot: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(k, 3) ``dh_w/dt + w x h_w``: minus the torque the wheel array applies to the base."""
    return h_dot + np.cross(w, h_w)


def rotation_vector(quat_rel: np.ndarray) -> np.ndarray:
    """``log3`` of a unit quaternion ``[x, y, z, w]`` (rad, the attitude error of the PD law)."""
    xyz = np.asarray(quat_rel[:3], dtype=float)
    w = float(quat_rel[3])
    if w < 0.0:
        xyz, w = -xyz, -w
    s = float(np.linalg.norm(xyz))
    if s < 1e-12:
        return 2.0 * xyz
    return (2.0 * math.atan2(s, w) / s) * xyz
