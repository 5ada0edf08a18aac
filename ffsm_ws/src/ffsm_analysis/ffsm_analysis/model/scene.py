"""Positions of the arm, the end effector and the payload along a motion (markers, animations).

ROS-free: the planner node turns these into ``visualization_msgs/MarkerArray``, ``plots`` into
an animation.  All positions are inertial [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.description import description_to_urdf, load_description
from ffsm_analysis.model.free_floating import FreeFloatingManipulator


@dataclass
class MotionScene:
    """Per-sample positions: joint origins (base first), end effector, payload CoM."""

    times: np.ndarray       # (k,) s
    chain: np.ndarray       # (k, n + 2, 3): base origin, joint origins 2..n+1, end effector
    ee: np.ndarray          # (k, 3) end-effector frame origin
    payload: np.ndarray     # (k, 3) payload CoM (p_load in the last link's frame)
    base_rotation: np.ndarray   # (k, 3, 3) base attitude


def motion_scene(system: FreeFloatingManipulator, times: np.ndarray, q: np.ndarray,
                 base: np.ndarray, payload_com: np.ndarray,
                 ee_frame: str = '') -> MotionScene:
    """Forward kinematics of a motion: ``q`` (k, n) rad, ``base`` (k, 7) XYZQUAT inertial."""
    model = system.model
    data = model.createData()
    ee_id = system.ee_id if not ee_frame else model.getFrameId(ee_frame)
    if ee_id >= len(model.frames):
        raise ValueError(f'end_effector_frame: no frame {ee_frame!r} in the model')
    k = len(times)
    chain = np.zeros((k, model.njoints + 1, 3))
    ee = np.zeros((k, 3))
    pay = np.zeros((k, 3))
    rot = np.zeros((k, 3, 3))
    com = np.asarray(payload_com, dtype=float)
    for i in range(k):
        qf = np.r_[np.asarray(base[i], dtype=float), np.asarray(q[i], dtype=float)]
        pin.framesForwardKinematics(model, data, qf)
        for j in range(1, model.njoints):
            chain[i, j - 1] = data.oMi[j].translation
        ee[i] = data.oMf[ee_id].translation
        chain[i, -2] = ee[i]
        chain[i, -1] = data.oMi[system.last_joint].act(com)
        pay[i] = chain[i, -1]
        rot[i] = data.oMi[1].rotation
    # the last row holds the payload; the arm chain ends at the end effector
    return MotionScene(np.asarray(times, dtype=float), chain[:, :-1], ee, pay, rot)


def robot_description_text(model_file: str, robot_description: str = '') -> str:
    """URDF text of a scenario's model: the override, the URDF file, or the DH YAML as URDF."""
    if robot_description.strip():
        return robot_description
    p = Path(model_file)
    if p.suffix == '.urdf':
        return p.read_text()
    return description_to_urdf(load_description(p))
