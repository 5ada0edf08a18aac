"""Momentum-conservation estimate of the base rotation a payload forces (a plausibility check).

The task prescribes the end-effector pose in inertial space, hence the payload's whole motion
(CoM ``p_L``, velocity ``v_L``, angular velocity ``w_e``), whatever the arm does.  Split the system
into the payload (mass ``m_L``) and the rest (base + arm, mass ``M_r = m - m_L``, CoM ``c_r``).
Zero total momentum (Eq. 2) fixes the system CoM ``c``, so ``M_r (c_r - c) = -m_L (p_L - c)`` and
``M_r v_r = -m_L v_L``: the rest recoils.  The angular momentum about ``c`` is then

    0 = I_L w_e + m_L (p_L - c) x v_L + M_r (c_r - c) x v_r + L_r
      = I_L w_e + (m_L m / M_r) (p_L - c) x v_L + L_r,

with ``L_r`` the rest's angular momentum about its own CoM.  The first two terms,
``H_L = I_L w_e + mu' (p_L - c) x v_L`` with ``mu' = m_L m / M_r`` (the two-body reduced mass
``m_L M_r / m`` times ``(m / M_r)^2``, because ``p_L - c_r = (m / M_r)(p_L - c)``), depend on the
path alone.  If the base's rotation alone carried ``L_r = -H_L``, ``w_b ~ -I_b^-1 H_L`` and

    Delta theta_b ~ | integral I_b^-1 H_L dt |.

Dropping the recoil (``mu' = m_L``) reads low by ``M_r / m``, about ``m_b / (m_b + m_L)``.  What
this leaves out is the arm's own momentum about ``c_r``, which the motion without payload also
has: the estimate is the *payload's part* of the base rotation, i.e. the simulated rotation at
``lam`` minus the one at ``lam = 0`` (``test_tracking.py``: within 0.2 % on the base-inertia
variant, 2-3 % high on the printed case, whose base inertia is not large against the arm's).  It
needs no inverse kinematics.
"""

from __future__ import annotations

import numpy as np

from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.tracking import TrajectoryTracker


def base_rotation_estimate(tracker: TrajectoryTracker, payload: Payload, lam: float) -> float:
    """Estimated payload-induced base rotation (rad) over the task for coefficient ``lam``."""
    inertia = payload.inertia_of(lam)
    if inertia is None:
        return 0.0
    sysm = tracker.system
    fused = sysm.with_payload(payload, lam)           # private: the system is shared
    c0 = fused.center_of_mass(tracker.q0)
    m_tot = float(sum(fused.model.inertias[j].mass for j in range(1, fused.model.njoints)))
    m_l = inertia.mass
    mu = m_l * m_tot / (m_tot - m_l)                 # m_L m / M_r: payload plus the rest's recoil
    i_b = sysm.model.inertias[1].inertia
    ee_in_link = sysm.model.frames[sysm.ee_id].placement
    com_in_ee = ee_in_link.actInv(inertia.lever)
    rot_in_ee = ee_in_link.rotation.T
    path, dt = tracker.path, tracker.task.dt
    r_b0 = tracker.task.base_pose_ini.rotation
    acc = np.zeros(3)
    for i in range(path.samples):
        r_e, p_e = path.rotation[i], path.position[i]
        v_e, w_e = path.velocity[i, :3], path.velocity[i, 3:]
        p_l = p_e + r_e @ com_in_ee
        v_l = v_e + np.cross(w_e, p_l - p_e)
        r_l = r_e @ rot_in_ee
        h = r_l @ inertia.inertia @ r_l.T @ w_e + mu * np.cross(p_l - c0, v_l)
        acc += np.linalg.solve(r_b0 @ i_b @ r_b0.T, h) * dt
    # The accumulated rotation vector, not wrapped to [0, pi]: an order of magnitude past ~1 rad.
    return float(np.linalg.norm(acc))
