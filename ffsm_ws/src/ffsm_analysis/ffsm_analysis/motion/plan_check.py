"""Is a motion plan physically one of ours?  Momentum conservation along a received motion.

A free-floating system with internal (joint) torques only keeps its total momentum (Eqs. 1-2):
every sample of a motion the analysis computed has the same centroidal momentum, zero for the
paper's tasks.  A plan read from the ROS graph (``/ffsm/mlcc_result``, which any peer can
publish) is checked against the receiving node's own model before it is republished: joint
values and base poses made up by someone else do not conserve it (issue #25, N2).

:func:`verify_motion` checks *every* sample (issue #31, R1): finite values inside the model's
joint limits, joint velocities that are the finite differences of the positions (Eq. 11), base
poses that are the integral of the base twist on SE(3) (Eq. 13), and the momentum of each
sample.  A motion with zero velocities that moves, or one altered at a few samples, fails.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.errors import InputError
from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.model.payload import composite_body

MOMENTUM_TOLERANCE = 1e-6   # relative to the momentum the joint motion alone carries
# Step consistency (Eqs. 11, 13) relative to the motion's largest step; a computed motion is
# exact to rounding (~1e-15), the message's nanosecond times add ~1e-9 s x the rate.
STEP_TOLERANCE = 1e-6
LIMIT_SLACK = 1e-9          # rad (or m) beyond a joint limit still taken as on it


class MotionRejected(InputError):
    """A received motion is not one this model can perform; the message says where and why."""


def momentum_drift(system: FreeFloatingManipulator, base: np.ndarray, q: np.ndarray,
                   qdot: np.ndarray, base_twist: np.ndarray,
                   payload: pin.Inertia | None = None, samples: int | None = None,
                   wheels: np.ndarray | None = None) -> float:
    """Largest change of the centroidal momentum along the motion, relative to its scale.

    ``base`` (k, 7) XYZQUAT, ``q``/``qdot`` (k, n), ``base_twist`` (k, 6) the *inertial* base
    twist ``[v; w]`` of the base frame origin (as ``TrackingResult.base_velocity`` and
    ``MotionPlan`` carry it); ``payload`` the payload's spatial inertia in the last link frame
    (fused with the last link as in Eq. 5).  Every sample is checked (``samples``: that many
    evenly spaced ones instead).
    ``wheels`` (k, 3): the momentum stored in the base's wheels, base frame (issue #22; None:
    a free-floating base); the total, bodies plus ``R_b h_w``, is what is conserved.
    The scale is the largest momentum of the joint motion alone, so that the value says how
    much of what the base had to cancel was not cancelled.
    """
    model = _carrying(system, payload)
    data = model.createData()
    k = q.shape[0]
    picks = (np.arange(k) if samples is None else
             np.unique(np.linspace(0, k - 1, min(samples, k)).round().astype(int)))
    h0, worst, scale = None, 0.0, 0.0
    for i in picks:
        qi = np.r_[base[i], q[i]]
        r = pin.Quaternion(base[i, 6], base[i, 3], base[i, 4], base[i, 5]).toRotationMatrix()
        v = np.r_[r.T @ base_twist[i, :3], r.T @ base_twist[i, 3:], qdot[i]]
        ag = pin.computeCentroidalMap(model, data, qi)
        h = ag @ v
        if wheels is not None:
            h[3:] += r @ wheels[i]
        scale = max(scale, float(np.abs(ag[:, 6:] @ qdot[i]).max()))
        h0 = h if h0 is None else h0
        worst = max(worst, float(np.abs(h - h0).max()))
    return worst / scale if scale > 0.0 else 0.0


def _carrying(system: FreeFloatingManipulator, payload: pin.Inertia | None) -> pin.Model:
    """A copy of the model whose last link carries ``payload`` (from the bare link)."""
    model = system.model.copy()            # its last link may hold another fused payload:
    link = system.link_inertia             # start from the bare link (``link_inertia``)
    model.inertias[system.last_joint] = (
        composite_body(link.mass, link.lever, link.inertia, payload.mass, payload.lever,
                       payload.inertia) if payload is not None and payload.mass > 0.0
        else link.copy())
    return model


def _worst(err: np.ndarray, tol: np.ndarray) -> tuple[int, int] | None:
    """(sample, column) of the largest excess of ``err`` over ``tol``, or None."""
    excess = err - tol
    if excess.size == 0 or not np.any(excess > 0.0):
        return None
    i, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
    return int(i), int(j)


def check_joint_limits(system: FreeFloatingManipulator, q: np.ndarray) -> None:
    """Every sample's bounded joints inside the model's limits (unbounded ones: finite)."""
    bounded = ~np.asarray(system.unbounded, dtype=bool)
    lo = np.where(bounded, system.q_min - LIMIT_SLACK, -np.inf)
    hi = np.where(bounded, system.q_max + LIMIT_SLACK, np.inf)
    if not np.all(np.isfinite(q)):
        raise MotionRejected('motion: joint positions must be finite')
    bad = np.argwhere((q < lo) | (q > hi))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        raise MotionRejected(
            f'motion point {i}: joint {system.joint_names[j]!r} = {q[i, j]:.6g} rad is outside '
            f'its limits [{system.q_min[j]:.6g}, {system.q_max[j]:.6g}] ({len(bad)} values out '
            'of limits)')


def joint_step_error(times: np.ndarray, q: np.ndarray, qdot: np.ndarray) -> float:
    """Largest ``|q_{i+1} - q_i - qdot_i dt_i|`` relative to the largest step (Eq. 11).

    Raises :class:`MotionRejected` naming the sample and joint when it exceeds
    :data:`STEP_TOLERANCE`: velocities that are not those of the positions (zero velocities on
    a motion that moves, or positions altered at some samples).
    """
    if q.shape[0] < 2:
        return 0.0
    dt = np.diff(times)[:, None]
    dq, pred = np.diff(q, axis=0), qdot[:-1] * dt
    scale = max(float(np.abs(dq).max()), float(np.abs(pred).max()))
    err = np.abs(dq - pred)
    tol = STEP_TOLERANCE * scale + 2e-9 * np.abs(qdot[:-1]) + 1e-12
    where = _worst(err, tol)
    if where is not None:
        i, j = where
        raise MotionRejected(
            f'motion point {i + 1}: joint {j} moved {dq[i, j]:.6g} rad in {dt[i, 0]:.6g} s, its '
            f'velocity {qdot[i, j]:.6g} rad/s says {pred[i, j]:.6g} (Eq. 11): the velocities are '
            f'not those of the positions ({int(np.sum(err > tol))} steps)')
    return float(err.max() / scale) if scale > 0.0 else 0.0


def base_step_error(times: np.ndarray, base: np.ndarray, base_twist: np.ndarray) -> float:
    """Largest base pose step not explained by the base twist (Eq. 13), relative.

    ``base_{i+1} = base_i exp6(v_local,i dt_i)`` with the local twist ``R_i^T [v; w]``, as the
    tracking integrates it (``pin.integrate`` of the free flyer).  Raises
    :class:`MotionRejected` naming the sample when the error exceeds :data:`STEP_TOLERANCE`.
    """
    k = base.shape[0]
    if k < 2:
        return 0.0
    dt = np.diff(times)
    err, step = np.zeros(k - 1), np.zeros(k - 1)
    poses = [pin.XYZQUATToSE3(b) for b in base]
    for i in range(k - 1):
        r = poses[i].rotation
        nu = np.r_[r.T @ base_twist[i, :3], r.T @ base_twist[i, 3:]] * dt[i]
        step[i] = float(np.abs(nu).max())
        miss = (poses[i] * pin.exp6(nu)).actInv(poses[i + 1])
        err[i] = float(np.abs(pin.log6(miss).vector).max())
    scale = max(float(step.max()), float(np.abs(np.diff(base[:, :3], axis=0)).max()))
    tol = STEP_TOLERANCE * scale + 2e-9 * np.abs(base_twist[:-1]).max(axis=1) + 1e-12
    bad = np.flatnonzero(err > tol)
    if bad.size:
        i = int(bad[np.argmax(err[bad] - tol[bad])])
        raise MotionRejected(
            f'motion point {i + 1}: the base pose is not the integral of the base twist (Eq. 13; '
            f'off by {err[i]:.3g} in {dt[i]:.6g} s, {bad.size} steps)')
    return float(err.max() / scale) if scale > 0.0 else 0.0


def verify_motion(system: FreeFloatingManipulator, times: np.ndarray, q: np.ndarray,
                  qdot: np.ndarray, base: np.ndarray, base_twist: np.ndarray,
                  payload: pin.Inertia | None = None,
                  wheels: np.ndarray | None = None) -> dict[str, float]:
    """Every sample of a received motion against this model (issue #31, R1).

    Joint limits (:func:`check_joint_limits`), Eq. 11 (:func:`joint_step_error`), Eq. 13
    (:func:`base_step_error`) and the momentum of every sample (:func:`momentum_drift`).
    Returns the three relative errors; raises :class:`MotionRejected` naming the sample.
    """
    arrays = (times, q, qdot, base, base_twist) + (() if wheels is None else (wheels,))
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise MotionRejected('motion: values must be finite')
    if times.size > 1 and np.any(np.diff(times) <= 0.0):
        raise MotionRejected('motion: time_from_start must increase')
    check_joint_limits(system, q)
    out = {'joint_step': joint_step_error(times, q, qdot),
           'base_step': base_step_error(times, base, base_twist)}
    drift = momentum_drift(system, base, q, qdot, base_twist, payload, wheels=wheels)
    if not drift <= MOMENTUM_TOLERANCE:
        raise MotionRejected(f'motion: momentum not conserved on this model (relative change '
                             f'{drift:.3g} > {MOMENTUM_TOLERANCE:g}): not a free-floating '
                             'motion of this robot and payload')
    out['momentum'] = drift
    return out
