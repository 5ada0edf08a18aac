"""Is a motion plan physically one of ours?  Momentum conservation along a received motion.

A free-floating system with internal (joint) torques only keeps its total momentum (Eqs. 1-2):
every sample of a motion the analysis computed has the same centroidal momentum, zero for the
paper's tasks.  A plan read from the ROS graph (``/ffsm/mlcc_result``, which any peer can
publish) is checked against the receiving node's own model before it is republished: joint
values and base poses made up by someone else do not conserve it (issue #25, N2).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.model.payload import composite_body

MOMENTUM_TOLERANCE = 1e-6   # relative to the momentum the joint motion alone carries


def momentum_drift(system: FreeFloatingManipulator, base: np.ndarray, q: np.ndarray,
                   qdot: np.ndarray, base_twist: np.ndarray,
                   payload: pin.Inertia | None = None, samples: int = 40,
                   wheels: np.ndarray | None = None) -> float:
    """Largest change of the centroidal momentum along the motion, relative to its scale.

    ``base`` (k, 7) XYZQUAT, ``q``/``qdot`` (k, n), ``base_twist`` (k, 6) the *inertial* base
    twist ``[v; w]`` of the base frame origin (as ``TrackingResult.base_velocity`` and
    ``MotionPlan`` carry it); ``payload`` the payload's spatial inertia in the last link frame
    (fused with the last link as in Eq. 5).  ``samples`` evenly spaced samples are checked.
    ``wheels`` (k, 3): the momentum stored in the base's wheels, base frame (issue #22; None:
    a free-floating base); the total, bodies plus ``R_b h_w``, is what is conserved.
    The scale is the largest momentum of the joint motion alone, so that the value says how
    much of what the base had to cancel was not cancelled.
    """
    model = system.model.copy()            # its last link may hold another fused payload:
    data = model.createData()              # start from the bare link (``link_inertia``)
    link = system.link_inertia
    model.inertias[system.last_joint] = (
        composite_body(link.mass, link.lever, link.inertia, payload.mass, payload.lever,
                       payload.inertia) if payload is not None and payload.mass > 0.0
        else link.copy())
    k = q.shape[0]
    picks = np.unique(np.linspace(0, k - 1, min(samples, k)).round().astype(int))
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
