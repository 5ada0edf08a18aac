"""Position-level inverse kinematics by Newton-Raphson iteration (Section 4, Eqs. 22-23)."""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.model.reach import check_reach


@dataclass
class IkResult:
    """Outcome of one IK solve; ``q`` is meaningful only when ``success``."""

    success: bool
    q: np.ndarray
    iterations: int
    residual_position: float     # m
    residual_orientation: float  # rad
    message: str


@dataclass(frozen=True)
class IkSettings:
    """Tolerance xi on ||dq|| and iteration cap N of the IK (Eqs. 22-23).

    The one place for their defaults (a scenario's ``ik`` section, a request's empty fields).
    """

    tolerance: float = 1e-3
    max_iterations: int = 100

    def __post_init__(self) -> None:
        tol = float(self.tolerance)
        if not (math.isfinite(tol) and tol > 0.0):
            raise ValueError(f'ik.tolerance: must be finite and > 0, got {self.tolerance!r}')
        if isinstance(self.max_iterations, bool) or int(self.max_iterations) < 1:
            raise ValueError(f'ik.max_iterations: must be an integer >= 1, got '
                             f'{self.max_iterations!r}')
        object.__setattr__(self, 'tolerance', tol)
        object.__setattr__(self, 'max_iterations', int(self.max_iterations))

    @classmethod
    def from_dict(cls, section: dict | None) -> IkSettings:
        """From a scenario's ``ik`` section (missing keys: the defaults; errors name the key)."""
        d = dict(section or {})
        return cls(d.get('tolerance', cls.tolerance),
                   d.get('max_iterations', cls.max_iterations))

    def over(self, tolerance: float = 0.0, max_iterations: int = 0) -> IkSettings:
        """These settings with a request's fields where given (0: keep these)."""
        return IkSettings(float(tolerance) or self.tolerance,
                          int(max_iterations) or self.max_iterations)


def wrap_to_limits(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                   revolute: np.ndarray | None = None) -> np.ndarray | None:
    """Shift each angle by multiples of 2 pi into [q_min, q_max]; None if impossible.

    Coordinates with ``revolute[k]`` False (prismatic joints) are not wrapped, only checked.
    """
    out = q.copy()
    for k in range(q.size):
        if revolute is not None and not revolute[k]:
            if not q_min[k] - 1e-12 <= q[k] <= q_max[k] + 1e-12:
                return None
            continue
        v = q_min[k] + math.remainder(q[k] - q_min[k] - math.pi, 2 * math.pi) + math.pi
        if not q_min[k] - 1e-12 <= v <= q_max[k] + 1e-12:
            return None
        out[k] = min(max(v, q_min[k]), q_max[k])
    return out


def solve_initial_configuration(system: FreeFloatingManipulator, target: pin.SE3,
                                q_seed: np.ndarray, base: pin.SE3 | None = None,
                                tolerance: float = IkSettings.tolerance,
                                max_iterations: int = IkSettings.max_iterations,
                                pose_tolerance: float = 1e-6) -> IkResult:
    """Newton-Raphson IK from seed q_r to the end-effector pose ``target`` (base held fixed).

    Each iteration forms ``Delta = T_r^-1 T_ini - E_4`` (Eq. 23), the differential motion
    ``D = [dx, dy, dz, delta_x, delta_y, delta_z]`` in Sigma_E, and ``dq = J_m^+ D`` (Eq. 22) with
    J_m in Sigma_E; it stops when ``||dq|| <= tolerance`` (xi) and reports failure after
    ``max_iterations`` (N).  The converged angles are wrapped into the joint limits.
    """
    base = pin.SE3.Identity() if base is None else base
    q_seed = np.asarray(q_seed, dtype=float)
    if q_seed.shape != (system.n,) or not np.all(np.isfinite(q_seed)):
        raise ValueError(f'q_seed: expected {system.n} finite joint angles')
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError('tolerance: must be > 0')
    if int(max_iterations) < 1:
        raise ValueError('max_iterations: must be >= 1')
    model, data = system.model, system.data
    q = system.configuration(q_seed, base)
    t_ini = target.homogeneous
    for it in range(1, int(max_iterations) + 1):
        pin.framesForwardKinematics(model, data, q)
        t_r = data.oMf[system.ee_id].homogeneous
        delta = np.linalg.solve(t_r, t_ini) - np.eye(4)
        d = np.r_[delta[:3, 3], 0.5 * (delta[2, 1] - delta[1, 2]),
                  0.5 * (delta[0, 2] - delta[2, 0]), 0.5 * (delta[1, 0] - delta[0, 1])]
        j_m = pin.computeFrameJacobian(model, data, q, system.ee_id,
                                       pin.ReferenceFrame.LOCAL)[:, 6:]
        dq = np.linalg.lstsq(j_m, d, rcond=None)[0]
        q[7:] += dq
        if not np.all(np.isfinite(q)):
            break
        if np.linalg.norm(dq) <= tolerance:
            err = pin.log6(system.ee_pose(q).inverse() * target).vector
            ep, er = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
            wrapped = wrap_to_limits(q[7:], system.q_min, system.q_max, system.revolute)
            if wrapped is None:
                return IkResult(False, q[7:].copy(), it, ep, er,
                                'converged outside the joint limits')
            # One more Newton step from ||dq|| <= xi leaves a residual ~xi^2; report it.
            return IkResult(True, wrapped, it, ep, er, 'converged')
    pin.framesForwardKinematics(model, data, q)
    err = pin.log6(data.oMf[system.ee_id].inverse() * target).vector
    far = check_reach(system, target.translation, base, 'target')
    return IkResult(False, q[7:].copy(), int(max_iterations), float(np.linalg.norm(err[:3])),
                    float(np.linalg.norm(err[3:])),
                    (f'{far.message}; ' if far is not None else '')
                    + f'no convergence to ||dq|| <= {tolerance} in {max_iterations} iterations')
