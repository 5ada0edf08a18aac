"""Continuous Cartesian tracking by velocity-level inverse kinematics (Section 3.1, Eqs. 10-13).

At each sample i (t_i = i dt) with state (q_i, base pose_i):

1. ``J*`` and ``J_bm`` from the mass matrix and EE Jacobian (Eqs. 3-4);
2. ``qdot_i = A^+ b`` (Eq. 10) with ``A = J*`` in mode 1, ``A = [J*_v; J_bm,w]`` in modes 2/3
   (``[J*_w; J_bm,w]`` when the orientation is tracked, ``tracked='orientation'``), and ``b`` the
   desired velocity plus an optional closed-loop correction ``K e_i``;
3. ``q_{i+1} = q_i + qdot_i dt`` (Eq. 11); the base twist ``J_bm qdot_i`` (Eq. 12) is integrated
   on SE(3) (Eq. 13, exponential map instead of adding Euler angles);
4. base attitude ``Phi_b`` = ZYX Euler angles of ``R_b0^T R_b``;
5. joint torques by free-floating inverse dynamics with ``qddot_i = (qdot_i - qdot_{i-1}) / dt``.

Constraints are checked in the paper's order J* -> qdot -> q -> Phi_b -> tau (Section 3.3 (4))
and the simulation stops at the first violation when ``early_exit`` is set.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
import math
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from .constraints import ConstraintKind, ConstraintLimits
from .free_floating import LWA, FreeFloatingManipulator
from .payload import Payload
from .trajectory import CartesianPath, TaskError, TrapezoidalProfile, attitude_profile

AXIS_NAMES = ('alpha_b (z)', 'beta_b (y)', 'gamma_b (x)')


class TrackingMode(IntEnum):
    """The three tracking types of Section 3 (numbers as in ``ffsm_msgs/TaskDefinition``)."""

    POSE = 1
    POSITION_FIXED_BASE_ATTITUDE = 2
    POSITION_BASE_ATTITUDE_PROFILE = 3


@dataclass
class TrackingTask:
    """A trajectory tracking task: initial state, goal pose and timing (SI units, radians)."""

    q_ini: np.ndarray
    ee_pose_des: pin.SE3
    base_pose_ini: pin.SE3 = field(default_factory=pin.SE3.Identity)
    total_time: float = 80.0
    accel_time: float = 20.0
    decel_time: float = 20.0
    dt: float = 0.1
    mode: TrackingMode = TrackingMode.POSE
    base_attitude_final: np.ndarray | None = None   # 3x3, mode 3 only
    feedback_gain: float = 0.0                       # 1/s, closed-loop correction K
    tracked: str = 'position'                        # modes 2/3: 'position' or 'orientation'
    momentum: np.ndarray | None = None               # [P; L_G] (N s, N m s), None: zero (Eq. 2)

    def profile(self) -> TrapezoidalProfile:
        """Trapezoidal velocity profile of the task."""
        return TrapezoidalProfile(self.total_time, self.accel_time, self.decel_time)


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
        if self.kind == ConstraintKind.BASE_ATTITUDE:
            name = AXIS_NAMES[self.index]
        elif self.index >= 0:
            name = joint_names[self.index]
        else:
            name = '-'
        return (f'{self.kind.name.lower()} {name} at t = {self.time:.1f} s: value {self.value:.6g}'
                f' vs limit {self.limit:.6g}')


@dataclass
class TrackingResult:
    """Motion and constraint record of one simulation (arrays truncated at an early exit)."""

    feasible: bool
    violation: Violation | None
    times: np.ndarray
    q: np.ndarray               # (k, n) rad
    qdot: np.ndarray            # (k, n) rad/s
    qddot: np.ndarray           # (k, n) rad/s^2
    tau: np.ndarray             # (k, n) N m
    base: np.ndarray            # (k, 7) XYZQUAT of the base in the inertial frame
    base_euler: np.ndarray      # (k, 3) rad, Phi_b = [alpha_b, beta_b, gamma_b]
    limits: ConstraintLimits
    complete: bool              # True when every sample was simulated
    base_twist_local: np.ndarray | None = None   # (k, 6) Pinocchio local base twist [v; w]
    tracker: Any = field(default=None, repr=False)
    _ee_error: np.ndarray | None = field(default=None, repr=False)

    @property
    def ee_error(self) -> np.ndarray:
        """(k, 2) end-effector error [position m, orientation rad] (computed on first use)."""
        if self._ee_error is None:
            self._ee_error = (self.tracker.tracking_error(self) if self.tracker is not None
                              else np.full((self.times.size, 2), np.nan))
        return self._ee_error

    def base_velocity(self) -> np.ndarray:
        """(k, 6) inertial base twist ``[v_b; w_b]`` (Eq. 12), from the local twist."""
        out = np.zeros((self.times.size, 6))
        if self.base_twist_local is None:
            return out
        for i, xyzquat in enumerate(self.base):
            r = pin.Quaternion(xyzquat[6], xyzquat[3], xyzquat[4], xyzquat[5]).toRotationMatrix()
            out[i, :3] = r @ self.base_twist_local[i, :3]
            out[i, 3:] = r @ self.base_twist_local[i, 3:]
        return out

    @property
    def tau_max(self) -> float:
        """max_k max(|tau_k^min|, |tau_k^max|) over the simulated samples (N m)."""
        return float(np.max(np.abs(self.tau))) if self.tau.size else 0.0

    @property
    def phi_b_max(self) -> float:
        """Max over axes of max |Phi_b| (rad)."""
        return float(np.max(np.abs(self.base_euler))) if self.base_euler.size else 0.0

    def margins(self) -> dict[str, np.ndarray]:
        """Per-joint/per-axis ``limit - peak`` (SI; negative = violated) over simulated samples."""
        lim = self.limits
        q, qd, tau, eul = self.q, self.qdot, self.tau, self.base_euler
        return {
            'joint_angle': np.minimum(q.min(0) - lim.q_min, lim.q_max - q.max(0)),
            'joint_rate': lim.qdot_max - np.abs(qd).max(0),
            'joint_torque': np.minimum(tau.min(0) - lim.tau_min, lim.tau_max - tau.max(0)),
            'base_attitude': lim.base_attitude_max - np.abs(eul).max(0),
        }

    def family_margins(self) -> dict[str, float]:
        """Smallest margin per constraint family (Eqs. 17-19) over its *bounded* constraints.

        Only joints/axes with a finite limit count; a family without any (every joint
        continuous, no rate or torque limit) has margin ``math.inf``, never 0.  NaN only if
        the run's values are not finite (a singular run).
        """
        lim, m = self.limits, self.margins()
        bounded = {'joint_angle': np.isfinite(lim.q_min) | np.isfinite(lim.q_max),
                   'joint_rate': np.isfinite(lim.qdot_max),
                   'joint_torque': np.isfinite(lim.tau_min) | np.isfinite(lim.tau_max),
                   'base_attitude': np.isfinite(lim.base_attitude_max)}
        with np.errstate(invalid='ignore'):
            return {k: float(np.min(m[k][b])) if np.any(b) else math.inf
                    for k, b in bounded.items()}

    def near_boundary(self, kind: ConstraintKind | None = None, index: int = -1) -> bool:
        """Eq. 21 (set S_2): a constraint is within its tolerance of its boundary.

        With ``kind`` (and ``index`` >= 0) only that constraint is tested; otherwise any.
        """
        m, lim = self.margins(), self.limits
        tests = {ConstraintKind.JOINT_ANGLE: np.abs(m['joint_angle']) <= lim.tol_q,
                 ConstraintKind.JOINT_RATE: np.abs(m['joint_rate']) <= lim.tol_qdot,
                 ConstraintKind.JOINT_TORQUE: np.abs(m['joint_torque']) <= lim.tol_tau,
                 ConstraintKind.BASE_ATTITUDE:
                     np.abs(m['base_attitude']) <= lim.tol_base_attitude}
        if kind is None or kind not in tests:
            return bool(any(np.any(t) for t in tests.values()))
        t = tests[kind]
        return bool(t[index] if index >= 0 else np.any(t))

    def peak(self, kind: ConstraintKind, index: int) -> tuple:
        """``(kind, index, time, value, limit)`` of one constraint's worst sample in this run."""
        lim = self.limits
        if kind == ConstraintKind.JOINT_RATE:
            series, limit = np.abs(self.qdot[:, index]), lim.qdot_max[index]
        elif kind == ConstraintKind.BASE_ATTITUDE:
            series, limit = np.abs(self.base_euler[:, index]), lim.base_attitude_max[index]
        elif kind in (ConstraintKind.JOINT_ANGLE, ConstraintKind.JOINT_TORQUE):
            x = self.q if kind == ConstraintKind.JOINT_ANGLE else self.tau
            lo_lim, hi_lim = ((lim.q_min, lim.q_max) if kind == ConstraintKind.JOINT_ANGLE
                              else (lim.tau_min, lim.tau_max))
            lo, hi = x[:, index] - lo_lim[index], hi_lim[index] - x[:, index]
            k = int(np.argmin(np.minimum(lo, hi)))
            limit = hi_lim[index] if hi[k] <= lo[k] else lo_lim[index]
            return kind, index, float(self.times[k]), float(x[k, index]), float(limit)
        else:
            return kind, index, math.nan, math.nan, math.nan
        k = int(np.argmax(series))
        return kind, index, float(self.times[k]), float(series[k]), float(limit)

    def binding(self) -> tuple[ConstraintKind, int, float, float, float]:
        """Constraint closest to its boundary, scored by margin / tolerance.

        Returns ``(kind, index, time, value, limit)``; for a violated run, the violation.
        """
        if self.violation is not None:
            v = self.violation
            return v.kind, v.index, v.time, v.value, v.limit
        m, lim = self.margins(), self.limits
        scored = [(m['joint_rate'] / lim.tol_qdot, ConstraintKind.JOINT_RATE),
                  (m['joint_angle'] / lim.tol_q, ConstraintKind.JOINT_ANGLE),
                  (m['base_attitude'] / lim.tol_base_attitude, ConstraintKind.BASE_ATTITUDE),
                  (m['joint_torque'] / lim.tol_tau, ConstraintKind.JOINT_TORQUE)]
        ratios, kind = min(scored, key=lambda item: item[0].min())
        return self.peak(kind, int(np.argmin(ratios)))


class TrajectoryTracker:
    """Simulates one task for varying payload coefficients on one manipulator."""

    def __init__(self, system: FreeFloatingManipulator, task: TrackingTask,
                 limits: ConstraintLimits) -> None:
        self.system = system
        self.task = task
        n = system.n
        q_ini = np.asarray(task.q_ini, dtype=float)
        if q_ini.shape != (n,) or not np.all(np.isfinite(q_ini)):
            raise TaskError(f'task.q_ini: expected {n} finite joint angles, got {q_ini.shape}')
        if not np.isfinite(task.feedback_gain) or task.feedback_gain < 0.0:
            raise TaskError('task.feedback_gain: must be finite and >= 0')
        try:
            mode = TrackingMode(int(task.mode))
        except ValueError as exc:
            raise TaskError(f'task.tracking_mode: unknown mode {task.mode}') from exc
        self.mode = mode
        if task.tracked not in ('position', 'orientation'):
            raise TaskError(f"task.tracked_quantity: 'position' or 'orientation', got "
                            f'{task.tracked!r}')
        self._rows = slice(0, 3) if task.tracked == 'position' else slice(3, 6)
        self._momentum = None
        if task.momentum is not None:
            h0 = np.asarray(task.momentum, dtype=float)
            if h0.shape != (6,) or not np.all(np.isfinite(h0)):
                raise TaskError('task.initial_momentum: expected 6 finite numbers [P; L]')
            self._momentum = h0 if np.any(h0) else None
        self.limits = limits.validated(n)
        self.q0 = system.configuration(q_ini, task.base_pose_ini)
        self.start = system.ee_pose(self.q0)
        self.path = CartesianPath.straight_line(self.start, task.ee_pose_des, task.profile(),
                                                task.dt)
        r0 = task.base_pose_ini.rotation
        if mode == TrackingMode.POSITION_BASE_ATTITUDE_PROFILE:
            if task.base_attitude_final is None:
                raise TaskError('task.base_attitude_final: required in tracking mode 3')
            self.base_rot, self.base_w = attitude_profile(
                r0, np.asarray(task.base_attitude_final), task.profile(), self.path.times)
        else:
            k = self.path.samples
            self.base_rot = np.broadcast_to(r0, (k, 3, 3))
            self.base_w = np.zeros((k, 3))
        frame = system.model.frames[system.ee_id]
        self._ee_rot = frame.placement.rotation.copy()
        self._ee_pos = frame.placement.translation.copy()

    def simulate(self, payload: Payload | None = None, lam: float = 0.0,
                 early_exit: bool = True) -> TrackingResult:
        """Track the path with ``payload`` at coefficient ``lam`` (Sections 3.1 and 3.3 (4)).

        The motion does not depend on the checks, so they run vectorized on blocks of
        ``CHECK_BLOCK`` samples; the first violation reported is exactly the one a per-sample
        check in the paper's order J* -> qdot -> q -> Phi_b -> tau would find.  Joint torques are
        computed per block from the stored mass matrices and bias forces.
        """
        sysm = self.system
        sysm.set_payload(payload, lam)
        model, data = sysm.model, sysm.data
        n, dt = sysm.n, self.task.dt
        path, mode, gain = self.path, self.mode, self.task.feedback_gain
        k_tot = path.samples
        nv = n + 6
        qfull = np.zeros((k_tot, 7 + n))
        v_arr = np.zeros((k_tot, nv))
        qd_arr = v_arr[:, 6:]
        m_arr = np.zeros((k_tot, nv, nv))
        g_map = np.zeros((nv, n))                             # [J_bm; E_n]: qdot -> v
        g_map[6:] = np.eye(n)
        h_arr = np.zeros((k_tot, nv))
        checker = _BlockChecker(self, k_tot)
        q = self.q0.copy()
        vel_d = path.velocity
        ee_frame = sysm.ee_id
        potrf, potrs = lapack.dpotrf, lapack.dpotrs
        closed_loop = mode != TrackingMode.POSE or gain > 0.0
        drift = self._momentum is not None
        violation = None
        done = 0
        block_start = 0
        for i in range(k_tot):
            qfull[i] = q
            m = pin.crba(model, data, q)
            jac = pin.computeFrameJacobian(model, data, q, ee_frame, LWA)
            # (1) J* and J_bm (Eqs. 3-4) through the Cholesky factor of H_b.
            c_b, info = potrf(m[:6, :6], lower=1)
            if info != 0:
                violation = Violation(ConstraintKind.SINGULARITY, -1, path.times[i], math.nan,
                                      math.nan)
                break
            h_inv_hbm, _ = potrs(c_b, m[:6, 6:], lower=1)
            np.negative(h_inv_hbm, out=g_map[:6])          # J_bm (local) = -H_b^-1 H_bm
            j_star = jac @ g_map                              # J* = J_m + J_b J_bm
            if closed_loop:
                a, b = self._closed_loop_rows(i, q, j_star, g_map[:6])
            else:
                a, b = j_star, vel_d[i]
            if drift:
                # Non-zero momentum: v_b = J_bm qdot + v_drift with H_b v_drift = h (base frame).
                v_drift = self._drift_twist(q, c_b, pin.centerOfMass(model, data, q))
                b = b - self._drift_rows(q, jac[:, :6] @ v_drift, v_drift)
            # (2) qdot = A^+ b (Eq. 10): minimum-norm solution via the 6x6 normal matrix.
            c_a, info = potrf(a @ a.T, lower=1)
            if info != 0:
                violation = Violation(ConstraintKind.SINGULARITY, -1, path.times[i], math.nan,
                                      math.nan)
                break
            y, _ = potrs(c_a, b, lower=1)
            v = g_map @ (a.T @ y)                             # [J_bm qdot; qdot]
            if drift:
                v[:6] += v_drift
            v_arr[i] = v
            m_arr[i] = m
            h_arr[i] = pin.nonLinearEffects(model, data, q, v)
            done = i + 1
            # (3) joint path and base pose at t_{i+1} (Eqs. 11-13), integrated on SE(3).
            if i + 1 < k_tot:
                q = pin.integrate(model, q, v * dt)
            if early_exit and (done - block_start >= CHECK_BLOCK or done == k_tot):
                violation = checker.check(block_start, done, qfull, q, qd_arr, m_arr, h_arr)
                block_start = done
                if violation is not None:
                    break
        if not early_exit or violation is None:
            if block_start < done:
                found = checker.check(block_start, done, qfull, q, qd_arr, m_arr, h_arr,
                                      all_samples=True)
                violation = violation or found
            elif violation is None and done:
                violation = checker.first
        k = max(done, 1)
        complete = done == k_tot and (violation is None or not early_exit)
        feasible = violation is None and done == k_tot
        res = TrackingResult(
            feasible=feasible, violation=violation, times=path.times[:k].copy(),
            q=qfull[:k, 7:].copy(), qdot=qd_arr[:k].copy(), qddot=checker.qdd[:k],
            tau=checker.tau[:k],
            base=qfull[:k, :7].copy(), base_euler=checker.euler[:k],
            limits=self.limits, complete=complete, base_twist_local=v_arr[:k, :6].copy(),
            tracker=self)
        return res

    def _drift_twist(self, q: np.ndarray, c_b: np.ndarray, com: np.ndarray) -> np.ndarray:
        """Local base twist carrying the momentum [P; L_G] at zero joint rates (Eqs. 1-2)."""
        r_b = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        p, l_g = self._momentum[:3], self._momentum[3:]
        l_o = l_g + np.cross(com - q[:3], p)          # angular momentum about the base origin
        h_local = np.r_[r_b.T @ p, r_b.T @ l_o]
        return lapack.dpotrs(c_b, h_local, lower=1)[0]

    def _drift_rows(self, q: np.ndarray, ee_drift: np.ndarray,
                    v_drift: np.ndarray) -> np.ndarray:
        """Part of the right-hand side of Eq. 10 produced by the momentum drift."""
        if self.mode == TrackingMode.POSE:
            return ee_drift
        r_b = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        return np.r_[ee_drift[self._rows], r_b @ v_drift[3:]]

    def _closed_loop_rows(self, i: int, q: np.ndarray, j_star: np.ndarray,
                          j_bm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows and right-hand side of Eq. 10 for modes 2/3 or with the correction ``K e``."""
        data, gain = self.system.data, self.task.feedback_gain
        omi = data.oMi[self.system.last_joint]
        r_e = omi.rotation @ self._ee_rot
        e_p = self.path.position[i] - (omi.translation + omi.rotation @ self._ee_pos)
        if self.mode == TrackingMode.POSE:
            e_r = pin.log3(self.path.rotation[i] @ r_e.T)
            return j_star, self.path.velocity[i] + gain * np.r_[e_p, e_r]
        r_b = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        e_b = pin.log3(self.base_rot[i] @ r_b.T)
        rows = self._rows
        e_x = e_p if rows.start == 0 else pin.log3(self.path.rotation[i] @ r_e.T)
        a = np.vstack((j_star[rows], r_b @ j_bm[3:]))
        return a, np.r_[self.path.velocity[i, rows] + gain * e_x, self.base_w[i] + gain * e_b]

    def tracking_error(self, res: TrackingResult) -> np.ndarray:
        """End-effector ``[position (m), orientation (rad)]`` error of a run against the path."""
        out = np.zeros((res.times.size, 2))
        for i in range(res.times.size):
            m = self.system.ee_pose(np.r_[res.base[i], res.q[i]])
            out[i, 0] = np.linalg.norm(self.path.position[i] - m.translation)
            out[i, 1] = np.linalg.norm(pin.log3(self.path.rotation[i] @ m.rotation.T))
        return out


CHECK_BLOCK = 32


def _euler_zyx_from_quat(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray,
                         qw: np.ndarray) -> np.ndarray:
    """Vectorized ZYX Euler angles [phi_1 (z), phi_2 (y), phi_3 (x)] of unit quaternions."""
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    pitch = np.arcsin(np.clip(2.0 * (qw * qy - qz * qx), -1.0, 1.0))
    roll = np.arctan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    return np.stack((yaw, pitch, roll), axis=-1)


class _BlockChecker:
    """Vectorized constraint checks of a block of samples in the paper's order."""

    def __init__(self, tracker: TrajectoryTracker, k_tot: int) -> None:
        self.lim = tracker.limits
        self.dt = tracker.task.dt
        self.times = tracker.path.times
        n = tracker.system.n
        self.qdd = np.zeros((k_tot, n))
        self.tau = np.zeros((k_tot, n))
        self.euler = np.zeros((k_tot, 3))
        q0 = pin.Quaternion(tracker.q0[6], tracker.q0[3], tracker.q0[4], tracker.q0[5])
        self.q0_conj = np.array([-q0.x, -q0.y, -q0.z, q0.w])
        self.first: Violation | None = None

    def _relative_euler(self, quat: np.ndarray) -> np.ndarray:
        cx, cy, cz, cw = self.q0_conj
        x, y, z, w = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
        # q_rel = q0^-1 * q (Hamilton product), i.e. R_rel = R_b0^T R_b.
        rw = cw * w - cx * x - cy * y - cz * z
        rx = cw * x + cx * w + cy * z - cz * y
        ry = cw * y - cx * z + cy * w + cz * x
        rz = cw * z + cx * y - cy * x + cz * w
        return _euler_zyx_from_quat(rx, ry, rz, rw)

    def check(self, i0: int, i1: int, qfull: np.ndarray, q_next: np.ndarray,
              qd: np.ndarray, m: np.ndarray, h: np.ndarray,
              all_samples: bool = False) -> Violation | None:
        """Fill torques/attitudes of samples [i0, i1) and return the first violation.

        For sample j the order is qdot_j, q_{j+1}, Phi_b(t_{j+1}), tau_j.  With
        ``all_samples`` the first violation is remembered but the block is always filled.
        """
        lim, dt = self.lim, self.dt
        qd_prev = qd[i0 - 1] if i0 > 0 else np.zeros(qd.shape[1])
        qdd = np.diff(np.vstack((qd_prev, qd[i0:i1])), axis=0) / dt
        self.qdd[i0:i1] = qdd
        mb, mbm = m[i0:i1, :6, :6], m[i0:i1, :6, 6:]
        rhs = np.einsum('kij,kj->ki', mbm, qdd) + h[i0:i1, :6]
        a_b = -np.linalg.solve(mb, rhs[:, :, None])[:, :, 0]
        tau = (h[i0:i1, 6:] + np.einsum('kij,kj->ki', m[i0:i1, 6:, 6:], qdd)
               + np.einsum('kij,kj->ki', m[i0:i1, 6:, :6], a_b))
        self.tau[i0:i1] = tau
        # States at t_{j+1} for j in [i0, i1): rows i0+1 .. i1 of qfull, the last is q_next.
        k_tot = qfull.shape[0]
        nxt = np.vstack((qfull[i0 + 1:i1], q_next[None])) if i1 <= k_tot else qfull[i0 + 1:i1]
        has_next = np.arange(i0, i1) + 1 < k_tot
        eul = self._relative_euler(nxt[:, 3:7])
        self.euler[i0 + 1:min(i1 + 1, k_tot)] = eul[has_next]
        qm = nxt[:, 7:]
        bad = [np.abs(qd[i0:i1]) - lim.qdot_max,
               np.where(has_next[:, None], np.maximum(qm - lim.q_max, lim.q_min - qm), -1.0),
               np.where(has_next[:, None], np.abs(eul) - lim.base_attitude_max, -1.0),
               np.maximum(tau - lim.tau_max, lim.tau_min - tau)]
        any_bad = np.stack([np.any(b > 0.0, axis=1) for b in bad])     # (4, block)
        rows = np.nonzero(np.any(any_bad, axis=0))[0]
        if rows.size == 0:
            return None
        r = int(rows[0])
        order = int(np.argmax(any_bad[:, r]))
        j = int(np.argmax(bad[order][r]))
        i = i0 + r
        t = float(self.times[i])
        if order == 0:
            v = Violation(ConstraintKind.JOINT_RATE, j, t, float(abs(qd[i, j])),
                          float(lim.qdot_max[j]))
        elif order == 1:
            val = float(qm[r, j])
            v = Violation(ConstraintKind.JOINT_ANGLE, j, t + dt, val,
                          float(lim.q_max[j] if val > lim.q_max[j] else lim.q_min[j]))
        elif order == 2:
            v = Violation(ConstraintKind.BASE_ATTITUDE, j, t + dt, float(abs(eul[r, j])),
                          float(lim.base_attitude_max[j]))
        else:
            val = float(tau[r, j])
            v = Violation(ConstraintKind.JOINT_TORQUE, j, t, val,
                          float(lim.tau_max[j] if val > lim.tau_max[j] else lim.tau_min[j]))
        if all_samples:
            self.first = self.first or v
        return v
