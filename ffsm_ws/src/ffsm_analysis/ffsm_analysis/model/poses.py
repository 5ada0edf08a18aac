"""Pose vectors of the paper and their conversion to SE(3).

The paper writes poses as ``x = [x, y, z, phi_1, phi_2, phi_3]`` (m, rad), e.g.
``x_e_ini = [-4.55, -6.7, 7.85, 1.5, 0, -3]``.  Its own configurations A and B settle the angle
convention: ``R = Rz(phi_1) Ry(phi_2) Rx(phi_3)`` (intrinsic z-y'-x'', i.e. yaw-pitch-roll with
yaw first).  The base attitude ``Phi_b = [alpha_b, beta_b, gamma_b]`` uses the same convention,
relative to the initial base attitude.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

EULER_SEQ = 'ZYX'
EULER_CONVENTION = 'ZYX intrinsic: R = Rz(phi_1) Ry(phi_2) Rx(phi_3)'


def pose_from_vector(x: np.ndarray) -> pin.SE3:
    """SE(3) from ``[x, y, z, phi_1, phi_2, phi_3]`` with ``R = Rz(phi_1) Ry(phi_2) Rx(phi_3)``."""
    x = np.asarray(x, dtype=float)
    if x.shape != (6,):
        raise ValueError(f'pose vector: expected 6 numbers, got shape {x.shape}')
    return pin.SE3(Rotation.from_euler(EULER_SEQ, x[3:]).as_matrix(), x[:3].copy())


def vector_from_pose(m: pin.SE3) -> np.ndarray:
    """Inverse of :func:`pose_from_vector` (angles in (-pi, pi])."""
    return np.r_[m.translation, euler_zyx(m.rotation)]


def euler_zyx(rot: np.ndarray) -> np.ndarray:
    """Angles ``[phi_1, phi_2, phi_3]`` with ``rot = Rz(phi_1) Ry(phi_2) Rx(phi_3)``."""
    sp = -rot[2, 0]
    sp = 1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp)
    return np.array([math.atan2(rot[1, 0], rot[0, 0]), math.asin(sp),
                     math.atan2(rot[2, 1], rot[2, 2])])


def pose_text(m: pin.SE3) -> str:
    """A pose as a ``geometry_msgs/Pose`` YAML mapping (pastable into a request), 6 digits."""
    p = m.translation
    q = pin.Quaternion(m.rotation)         # as geometry_msgs conversions write it
    return (f'{{position: {{x: {p[0]:.6g}, y: {p[1]:.6g}, z: {p[2]:.6g}}}, orientation: '
            f'{{x: {q.x:.6g}, y: {q.y:.6g}, z: {q.z:.6g}, w: {q.w:.6g}}}}}')


def displaced(start: pin.SE3, displacement: pin.SE3) -> pin.SE3:
    """Goal of a displacement in the inertial frame applied to ``start``.

    Position ``p_0 + d_p``, rotation ``R_d R_0``: the displacement's rotation about inertial
    axes through the end effector (``TaskDefinition.ee_displacement``).
    """
    return pin.SE3(displacement.rotation @ start.rotation,
                   start.translation + displacement.translation)
