"""Cartesian tasks: the straight line of Section 3.1 (trapezoidal velocity) and waypoint paths.

A waypoint trajectory (:class:`EeTrajectory`) is interpolated on SE(3) per segment by cubic
Hermite curves in position and in the rotation vector relative to the segment's first waypoint
(``R(t) = R_k Exp(phi(t))``), with knot velocities that are given or else zero at both ends and,
at interior waypoints, the time-weighted mean of the adjacent segments' mean velocities (three-
point rule, linear and angular alike).  Position, orientation and the linear and angular
velocities are continuous (C1); accelerations jump at waypoints.
"""


from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import functools

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicHermiteSpline

from ffsm_analysis.model.errors import InputError
from ffsm_analysis.model.poses import pose_text

MAX_SAMPLES = 100_000     # bounds the per-sample arrays of a run and its run time


class TaskError(InputError):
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


def _steps(duration: float, dt: float, what: str) -> int:
    """Number of control periods in ``duration``; it must be a positive integer."""
    if not np.isfinite(dt) or dt <= 0.0:
        raise TaskError(f'task.control_period: must be > 0 s, got {dt}')
    steps = duration / dt
    n_steps = int(round(steps))
    if n_steps < 1 or abs(steps - n_steps) > 1e-6 * max(1.0, steps):
        raise TaskError(f'task.control_period: {what} / control_period = {steps:.6g} '
                        'must be a positive integer')
    if n_steps > MAX_SAMPLES:
        raise TaskError(f'task.control_period: {n_steps} samples is too many (at most '
                        f'{MAX_SAMPLES}: raise the control period or shorten the motion)')
    return n_steps


START_TOLERANCE = (0.01, 0.01)    # m, rad: first waypoint vs the pose at t0


@dataclass
class EeTrajectory:
    """End-effector waypoints in the inertial frame: times (s), poses, optional velocities.

    ``times`` strictly increase (the motion's t0 is the first one); ``velocities`` (k, 6)
    ``[v; w]`` inertial, or None for zero at both ends and the three-point rule inside.
    """

    times: np.ndarray               # (k,)
    positions: np.ndarray           # (k, 3)
    rotations: np.ndarray           # (k, 3, 3)
    velocities: np.ndarray | None = None

    @classmethod
    def from_poses(cls, times: object, poses: list, velocities: object = None
                   ) -> EeTrajectory:
        """From pin.SE3 poses (or 4x4 matrices), validated (:meth:`validated`)."""
        mats = [np.asarray(p.homogeneous if hasattr(p, 'homogeneous') else p, dtype=float)
                for p in poses]
        for i, m in enumerate(mats):
            if m.shape != (4, 4):
                raise TaskError(f'task.ee_trajectory: point {i}: expected a pose')
        return cls(np.asarray(times, dtype=float), np.array([m[:3, 3] for m in mats]),
                   np.array([m[:3, :3] for m in mats]),
                   None if velocities is None else np.asarray(velocities, dtype=float)
                   ).validated()

    def validated(self) -> EeTrajectory:
        """Check shapes, finiteness, time order and rotations; the error names the point."""
        t = np.asarray(self.times, dtype=float)
        k = t.size
        if t.ndim != 1 or k < 2:
            raise TaskError(f'task.ee_trajectory: needs at least 2 points, got {t.size}')
        if self.positions.shape != (k, 3) or self.rotations.shape != (k, 3, 3):
            raise TaskError('task.ee_trajectory: one position and one rotation per point')
        for i in range(k):
            if not (np.isfinite(t[i]) and np.all(np.isfinite(self.positions[i]))
                    and np.all(np.isfinite(self.rotations[i]))):
                raise TaskError(f'task.ee_trajectory: point {i}: values must be finite')
            r = self.rotations[i]
            if (np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) <= 0.0):
                raise TaskError(f'task.ee_trajectory: point {i}: orientation is not a rotation')
            if i and t[i] <= t[i - 1]:
                raise TaskError(f'task.ee_trajectory: point {i}: time_from_start {t[i]:.9g} s '
                                f'is not after point {i - 1} ({t[i - 1]:.9g} s)')
        if t[0] < 0.0:
            raise TaskError('task.ee_trajectory: point 0: time_from_start must be >= 0')
        if self.velocities is not None:
            v = np.asarray(self.velocities, dtype=float)
            if v.shape != (k, 6):
                raise TaskError(f'task.ee_trajectory: velocities: give all {k} points or none')
            bad = np.nonzero(~np.all(np.isfinite(v), axis=1))[0]
            if bad.size:
                raise TaskError(f'task.ee_trajectory: point {int(bad[0])}: velocity must be '
                                'finite')
        return self

    @property
    def duration(self) -> float:
        """t_last - t_first (s)."""
        return float(self.times[-1] - self.times[0])

    def pose(self, i: int) -> pin.SE3:
        """Waypoint i as pin.SE3."""
        return pin.SE3(self.rotations[i], self.positions[i])

    def check_start(self, start: pin.SE3, what: str = 'the start pose') -> None:
        """The first waypoint must be the pose at t0 within :data:`START_TOLERANCE`."""
        d_p = float(np.linalg.norm(self.positions[0] - start.translation))
        d_r = float(np.linalg.norm(pin.log3(self.rotations[0] @ start.rotation.T)))
        if d_p > START_TOLERANCE[0] or d_r > START_TOLERANCE[1]:
            raise TaskError(f'task.ee_trajectory: point 0 is {d_p:.4g} m / {d_r:.4g} rad from '
                            f'{what} (tolerance {START_TOLERANCE[0]} m / '
                            f'{START_TOLERANCE[1]} rad); the first point must be that pose, '
                            f'{pose_text(start)}')

    def knot_velocities(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """(k, 6) inertial ``[v; w]`` at the waypoints (given, or the three-point rule)."""
        if self.velocities is not None:
            return np.asarray(self.velocities, dtype=float)
        t = self.times
        h = np.diff(t)
        lin = np.diff(pos, axis=0) / h[:, None]
        ang = np.array([rot[k] @ pin.log3(rot[k].T @ rot[k + 1]) / h[k]
                        for k in range(t.size - 1)])
        out = np.zeros((t.size, 6))
        for k in range(1, t.size - 1):
            wa, wb = h[k], h[k - 1]                  # weight of the other side's interval
            out[k, :3] = (wa * lin[k - 1] + wb * lin[k]) / (wa + wb)
            out[k, 3:] = (wa * ang[k - 1] + wb * ang[k]) / (wa + wb)
        return out


def _geodesic(r0: np.ndarray, axis_angle: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``R_0 exp(s_i log(R_0^T R_1))`` per sample (straight-line orientation)."""
    return np.array([r0 @ pin.exp3(si * axis_angle) for si in s])


@dataclass
class CartesianPath:
    """Sampled straight-line pose path from ``start`` to ``goal`` (inertial frame, Section 3.1).

    Orientation follows the geodesic ``R(t) = R_0 exp(s(t) log(R_0^T R_1))``, so the inertial
    angular velocity is ``w = ds/dt R_0 log(R_0^T R_1)`` exactly.  Samples are ``t_i = i dt``,
    i = 0..s with ``s = total_time / dt`` (Section 3.1).
    """

    times: np.ndarray           # (s+1,)
    position: np.ndarray        # (s+1, 3)
    # (s+1, 3, 3), or a picklable callable that computes them on first use of ``rotation``
    # (open-loop pose tracking, the MLCC/PSO hot path, integrates the velocity only).
    rotation_samples: np.ndarray | Callable[[], np.ndarray]
    velocity: np.ndarray        # (s+1, 6) [v; w], inertial
    path_rate: np.ndarray       # (s+1,) ds/dt of the straight line (zero for waypoint paths)

    @property
    def rotation(self) -> np.ndarray:
        """(s+1, 3, 3) desired end-effector orientation per sample."""
        if callable(self.rotation_samples):
            self.rotation_samples = self.rotation_samples()
        return self.rotation_samples

    @classmethod
    def straight_line(cls, start: pin.SE3, goal: pin.SE3, profile: TrapezoidalProfile,
                      dt: float) -> CartesianPath:
        """Discretize the task with control period ``dt`` (s)."""
        n_steps = _steps(profile.total_time, dt, 'total_time')
        times = np.arange(n_steps + 1) * dt
        s, ds, _ = profile.evaluate(times)
        dp = goal.translation - start.translation
        axis_angle = pin.log3(start.rotation.T @ goal.rotation)
        w_dir = start.rotation @ axis_angle
        position = start.translation + s[:, None] * dp
        rotation = functools.partial(_geodesic, start.rotation.copy(), axis_angle, s)
        velocity = np.c_[ds[:, None] * dp, ds[:, None] * w_dir]
        return cls(times, position, rotation, velocity, ds)

    @classmethod
    def from_waypoints(cls, trajectory: EeTrajectory, start: pin.SE3,
                       dt: float) -> CartesianPath:
        """Sample ``trajectory`` every ``dt`` (s) from its first waypoint.

        The first waypoint is replaced by ``start``, the actual pose at t0
        (:meth:`EeTrajectory.check_start` bounds the gap).
        """
        duration = trajectory.duration
        n_steps = _steps(duration, dt, 'task.ee_trajectory duration')
        times = np.arange(n_steps + 1) * dt
        rel = times + trajectory.times[0]
        rel[-1] = trajectory.times[-1]
        pos = trajectory.positions.copy()
        rot = trajectory.rotations.copy()
        pos[0], rot[0] = start.translation, start.rotation
        vel = trajectory.knot_velocities(pos, rot)
        spline = CubicHermiteSpline(trajectory.times, pos, vel[:, :3], axis=0)
        position = spline(rel)
        lin = spline(rel, 1)
        rotation = np.empty((times.size, 3, 3))
        ang = np.empty((times.size, 3))
        seg = np.clip(np.searchsorted(trajectory.times, rel, side='right') - 1, 0,
                      trajectory.times.size - 2)
        for k in np.unique(seg):
            t0, t1 = trajectory.times[k], trajectory.times[k + 1]
            h = t1 - t0
            phi1 = pin.log3(rot[k].T @ rot[k + 1])
            # Hermite data of phi(tau), tau in [0, 1]: phi'(0) = h R_k^T w_k (body rate at
            # phi = 0) and phi'(1) = h Jexp3(phi1)^-1 R_k+1^T w_k+1.
            d0 = h * rot[k].T @ vel[k, 3:]
            d1 = h * np.linalg.solve(pin.Jexp3(phi1), rot[k + 1].T @ vel[k + 1, 3:])
            idx = np.nonzero(seg == k)[0]
            tau = (rel[idx] - t0) / h
            # Cubic Hermite basis (phi(0) = 0 drops the h00 term) and its tau-derivative.
            h10, h01, h11 = tau**3 - 2 * tau**2 + tau, -2 * tau**3 + 3 * tau**2, tau**3 - tau**2
            g10, g01, g11 = 3 * tau**2 - 4 * tau + 1, -6 * tau**2 + 6 * tau, 3 * tau**2 - 2 * tau
            phi = h10[:, None] * d0 + h01[:, None] * phi1 + h11[:, None] * d1
            dphi = (g10[:, None] * d0 + g01[:, None] * phi1 + g11[:, None] * d1) / h
            for j, p_j, dp_j in zip(idx, phi, dphi, strict=True):
                r = rot[k] @ pin.exp3(p_j)
                rotation[j] = r
                ang[j] = r @ (pin.Jexp3(p_j) @ dp_j)
        return cls(times, position, rotation, np.c_[lin, ang], np.zeros(times.size))

    @property
    def samples(self) -> int:
        """Number of samples s + 1."""
        return self.times.size

    def pose(self, i: int) -> pin.SE3:
        """Desired pose at sample i."""
        return pin.SE3(self.rotation[i], self.position[i])


@dataclass(frozen=True)
class SmoothStepProfile:
    """``s(t) = 3 tau^2 - 2 tau^3``, ``tau = t / total_time``: zero rate at both ends.

    The base-attitude time scaling of tracking mode 3 along a waypoint trajectory.
    """

    total_time: float

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(s, ds/dt, d2s/dt2)`` at times ``t`` (clamped to [0, total_time])."""
        tf = self.total_time
        tau = np.clip(np.asarray(t, dtype=float), 0.0, tf) / tf
        return 3 * tau**2 - 2 * tau**3, (6 * tau - 6 * tau**2) / tf, (6 - 12 * tau) / tf**2


def attitude_profile(start: np.ndarray, goal: np.ndarray,
                     profile: TrapezoidalProfile | SmoothStepProfile,
                     times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base attitude profile for tracking mode 3: geodesic from ``start`` to ``goal`` rotations.

    Returns rotations (k, 3, 3) and inertial angular velocities (k, 3).
    """
    s, ds, _ = profile.evaluate(times)
    axis_angle = pin.log3(start.T @ goal)
    rots = np.array([start @ pin.exp3(si * axis_angle) for si in s])
    return rots, ds[:, None] * (start @ axis_angle)
