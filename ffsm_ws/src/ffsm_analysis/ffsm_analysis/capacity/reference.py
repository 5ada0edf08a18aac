"""Straightforward reference formulation of the tracking run and the MLCC search.

Used by tests and benchmarks as a second formulation of :mod:`tracking`: per sample it calls
:meth:`FreeFloatingManipulator.generalized_jacobian`, ``np.linalg.pinv`` (SVD) for Eq. 10,
:meth:`FreeFloatingManipulator.inverse_dynamics` for the torques and ``scipy`` for the Euler
angles, with no early exit; constraints are checked on the whole record afterwards.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from ffsm_analysis.capacity.mlcc import Evaluation, SearchSettings, repeated_line_search
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.tracking import TrackingMode, TrajectoryTracker


def reference_run(tracker: TrajectoryTracker, payload: Payload | None,
                  lam: float) -> dict[str, np.ndarray]:
    """Simulate every sample of the task (pose tracking, mode 1) and return the record."""
    if (tracker.mode != TrackingMode.POSE or tracker.task.feedback_gain != 0.0
            or tracker.task.momentum is not None):
        raise ValueError('reference_run: only open-loop pose tracking (mode 1, K = 0, h = 0)')
    sysm = tracker.system.with_payload(payload, lam)  # private: the system is shared
    path, dt = tracker.path, tracker.task.dt
    k = path.samples
    q = tracker.q0.copy()
    out = {key: np.zeros((k, sysm.n)) for key in ('q', 'qdot', 'qddot', 'tau')}
    out['euler'] = np.zeros((k, 3))
    r0 = tracker.task.base_pose_ini.rotation
    qd_prev = np.zeros(sysm.n)
    for i in range(k):
        g = sysm.generalized_jacobian(q)
        qd = np.linalg.pinv(g.j_star) @ path.velocity[i]
        v = np.r_[g.j_bm_local @ qd, qd]
        qdd = (qd - qd_prev) / dt
        qd_prev = qd
        tau, _ = sysm.inverse_dynamics(q, v, qdd)
        rb = sysm.base_pose(q).rotation
        out['euler'][i] = Rotation.from_matrix(r0.T @ rb).as_euler('ZYX')
        out['q'][i], out['qdot'][i], out['qddot'][i], out['tau'][i] = q[7:], qd, qdd, tau
        q = pin.integrate(sysm.model, q, v * dt)
    return out


def reference_feasible(tracker: TrajectoryTracker, record: dict[str, np.ndarray]) -> bool:
    """All constraints of Eqs. 17-19 hold on the whole record."""
    lim = tracker.limits
    return bool(np.all(np.abs(record['qdot']) <= lim.qdot_max)
                and np.all(record['q'] <= lim.q_max) and np.all(record['q'] >= lim.q_min)
                and np.all(np.abs(record['euler']) <= lim.base_attitude_max)
                and np.all(record['tau'] <= lim.tau_max) and np.all(record['tau'] >= lim.tau_min))


def _first_violation(tracker: TrajectoryTracker,
                     rec: dict[str, np.ndarray]) -> tuple[str, int] | None:
    """(family, joint/axis) first violated in time, in the paper's order, by a plain loop."""
    lim = tracker.limits
    k = rec['q'].shape[0]
    for j in range(k):
        checks = [('qdot', np.abs(rec['qdot'][j]) - lim.qdot_max)]
        if j + 1 < k:
            qn = rec['q'][j + 1]
            checks += [('q', np.maximum(qn - lim.q_max, lim.q_min - qn)),
                       ('euler', np.abs(rec['euler'][j + 1]) - lim.base_attitude_max)]
        t = rec['tau'][j]
        checks.append(('tau', np.maximum(t - lim.tau_max, lim.tau_min - t)))
        for family, over in checks:
            if np.any(over > 0.0):
                return family, int(np.argmax(over))
    return None


def _margin(tracker: TrajectoryTracker, rec: dict[str, np.ndarray], family: str,
            j: int) -> tuple[float, float]:
    lim = tracker.limits
    if family == 'q':
        col = rec['q'][:, j]
        return min(col.min() - lim.q_min[j], lim.q_max[j] - col.max()), lim.tol_q[j]
    if family == 'qdot':
        return lim.qdot_max[j] - np.abs(rec['qdot'][:, j]).max(), lim.tol_qdot[j]
    if family == 'tau':
        col = rec['tau'][:, j]
        return min(col.min() - lim.tau_min[j], lim.tau_max[j] - col.max()), lim.tol_tau[j]
    return (lim.base_attitude_max[j] - np.abs(rec['euler'][:, j]).max(),
            lim.tol_base_attitude[j])


def reference_mlcc(tracker: TrajectoryTracker, payload: Payload,
                   settings: SearchSettings | None = None) -> float:
    """lambda_max with :func:`reference_run` evaluations (same search, same S_2 rule)."""

    def evaluate(lam: float) -> Evaluation:
        rec = reference_run(tracker, payload, lam)
        return Evaluation(lam, reference_feasible(tracker, rec), False, rec)

    def near(best: Evaluation, upper: Evaluation) -> bool:
        # S_2 on the constraint violated first at the infeasible end (as mlcc.evaluate_mlcc).
        first = _first_violation(tracker, upper.detail)
        if first is None:
            return False
        margin, tol = _margin(tracker, best.detail, *first)
        return bool(abs(margin) <= tol)

    return repeated_line_search(evaluate, settings, near).lambda_max
