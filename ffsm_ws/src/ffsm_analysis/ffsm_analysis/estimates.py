"""Momentum-conservation estimate of the base attitude a payload forces (a plausibility check).

The task prescribes the end-effector pose in inertial space, hence the payload's whole motion,
whatever the arm does.  With zero total momentum the rest of the system must carry the payload's
angular momentum ``H_L = I_L w_e + m_L (p_L - c_0) x v_L`` (about the fixed system CoM c_0).  If
the base's rotation alone absorbed it, ``w_b ~ -I_b^-1 H_L``, so

    Delta theta_b ~ | integral I_b^-1 H_L dt |.

This ignores the arm's and the base's own translational terms; it is an order-of-magnitude check,
independent of the inverse kinematics, of the attitudes the full simulation reports.
"""

from __future__ import annotations

import numpy as np

from .payload import Payload
from .tracking import TrajectoryTracker


def base_rotation_estimate(tracker: TrajectoryTracker, payload: Payload, lam: float) -> float:
    """Estimated base rotation angle (rad) over the task for payload coefficient ``lam``."""
    inertia = payload.inertia_of(lam)
    if inertia is None:
        return 0.0
    sysm = tracker.system
    sysm.set_payload(payload, lam)
    c0 = sysm.center_of_mass(tracker.q0)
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
        h = r_l @ inertia.inertia @ r_l.T @ w_e + inertia.mass * np.cross(p_l - c0, v_l)
        acc += np.linalg.solve(r_b0 @ i_b @ r_b0.T, h) * dt
    sysm.set_payload(None)
    # The accumulated rotation vector, not wrapped to [0, pi]: an order of magnitude.
    return float(np.linalg.norm(acc))
