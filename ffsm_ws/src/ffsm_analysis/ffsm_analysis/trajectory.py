"""Cartesian task of Section 3.1: straight-line end-effector path, trapezoidal velocity."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

MAX_SAMPLES = 100_000     # bounds memory (a 13x13 mass matrix per sample) and run time


class TaskError(ValueError):
    """Invalid task definition; the message names the field."""


@dataclass(frozen=True)
class TrapezoidalProfile:
    """Normalized path parameter s(t) in [0, 1] with a trapezoidal velocity ds/dt.

    Accelerates uniformly for ``accel_time``, cruises, decelerates for ``decel_time``;
    ``total_time`` is t_f - t_0 (all seconds).
    """

    total_time: float
    accel_time: float
    decel_time: float

    def __post_init__(self) -> None:
        for name in ('total_time', 'accel_time', 'decel_time'):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise TaskError(f'task.{name}: must be finite, got {v}')
        if self.total_time <= 0.0:
            raise TaskError(f'task.total_time: must be > 0 s, got {self.total_time}')
        if self.accel_time < 0.0 or self.decel_time < 0.0:
            raise TaskError('task.accel_time/decel_time: must be >= 0 s')
        if self.accel_time + self.decel_time > self.total_time * (1 + 1e-12):
            raise TaskError(f'task.accel_time + task.decel_time ({self.accel_time} + '
                            f'{self.decel_time} s) exceeds task.total_time ({self.total_time} s)')

    @property
    def peak_rate(self) -> float:
        """Cruise value of ds/dt (1/s)."""
        return 1.0 / (self.total_time - 0.5 * (self.accel_time + self.decel_time))

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(s, ds/dt, d2s/dt2)`` at times ``t`` (clamped to [0, total_time])."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.total_time)
        ta, td, tf, vm = self.accel_time, self.decel_time, self.total_time, self.peak_rate
        t_dec = tf - td
        s = np.empty_like(t)
        ds = np.empty_like(t)
        dds = np.zeros_like(t)
        a = t < ta
        c = (t >= ta) & (t <= t_dec)
        d = t > t_dec
        s[a] = 0.5 * vm * t[a] ** 2 / ta if ta > 0 else 0.0
        ds[a] = vm * t[a] / ta if ta > 0 else vm
        dds[a] = vm / ta if ta > 0 else 0.0
        s[c] = vm * (t[c] - 0.5 * ta)
        ds[c] = vm
        r = tf - t[d]
        s[d] = 1.0 - (0.5 * vm * r ** 2 / td if td > 0 else 0.0)
        ds[d] = vm * r / td if td > 0 else 0.0
        dds[d] = -vm / td if td > 0 else 0.0
        return s, ds, dds


@dataclass
class CartesianPath:
    """Sampled straight-line pose path from ``start`` to ``goal`` (inertial frame, Section 3.1).

    Orientation follows the geodesic ``R(t) = R_0 exp(s(t) log(R_0^T R_1))``, so the inertial
    angular velocity is ``w = ds/dt R_0 log(R_0^T R_1)`` exactly.  Samples are ``t_i = i dt``,
    i = 0..s with ``s = total_time / dt`` (Section 3.1).
    """

    times: np.ndarray           # (s+1,)
    position: np.ndarray        # (s+1, 3)
    rotation: np.ndarray        # (s+1, 3, 3)
    velocity: np.ndarray        # (s+1, 6) [v; w], inertial
    path_rate: np.ndarray       # (s+1,) ds/dt

    @classmethod
    def straight_line(cls, start: pin.SE3, goal: pin.SE3, profile: TrapezoidalProfile,
                      dt: float) -> CartesianPath:
        """Discretize the task with control period ``dt`` (s)."""
        if not np.isfinite(dt) or dt <= 0.0:
            raise TaskError(f'task.control_period: must be > 0 s, got {dt}')
        steps = profile.total_time / dt
        n_steps = int(round(steps))
        if n_steps < 1 or abs(steps - n_steps) > 1e-6 * max(1.0, steps):
            raise TaskError(f'task.control_period: total_time / control_period = {steps:.6g} '
                            'must be a positive integer')
        if n_steps > MAX_SAMPLES:
            raise TaskError(f'task.control_period: {n_steps} samples is too many (at most '
                            f'{MAX_SAMPLES}: raise the control period or shorten the motion)')
        times = np.arange(n_steps + 1) * dt
        s, ds, _ = profile.evaluate(times)
        dp = goal.translation - start.translation
        axis_angle = pin.log3(start.rotation.T @ goal.rotation)
        w_dir = start.rotation @ axis_angle
        position = start.translation + s[:, None] * dp
        rotation = np.array([start.rotation @ pin.exp3(si * axis_angle) for si in s])
        velocity = np.c_[ds[:, None] * dp, ds[:, None] * w_dir]
        return cls(times, position, rotation, velocity, ds)

    @property
    def samples(self) -> int:
        """Number of samples s + 1."""
        return self.times.size

    def pose(self, i: int) -> pin.SE3:
        """Desired pose at sample i."""
        return pin.SE3(self.rotation[i], self.position[i])


def attitude_profile(start: np.ndarray, goal: np.ndarray, profile: TrapezoidalProfile,
                     times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base attitude profile for tracking mode 3: geodesic from ``start`` to ``goal`` rotations.

    Returns rotations (k, 3, 3) and inertial angular velocities (k, 3).
    """
    s, ds, _ = profile.evaluate(times)
    axis_angle = pin.log3(start.T @ goal)
    rots = np.array([start @ pin.exp3(si * axis_angle) for si in s])
    return rots, ds[:, None] * (start @ axis_angle)
