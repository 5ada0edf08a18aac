"""The model's link tree as TF sees it: inertial -> base link -> every URDF link.

ROS-free: the planner node turns these transforms into ``tf2_msgs/TFMessage`` on ``/tf``
(the base and the movable joints, per sample) and ``/tf_static`` (the fixed joints), so that
RViz's RobotModel shows the published ``robot_description`` moving as the analysis computed it.
Every transform comes from the core model's own forward kinematics (Pinocchio frames), parent
link to child link per URDF joint: ``T = (oMf_parent)^-1 oMf_child``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from ffsm_analysis.model.free_floating import FreeFloatingManipulator


@dataclass(frozen=True)
class TreeJoint:
    """One URDF joint between two links, with the Pinocchio frames of both links."""

    name: str
    parent: str
    child: str
    fixed: bool
    parent_frame: int
    child_frame: int


@dataclass
class LinkTree:
    """Root link (the base body) and the URDF joints below it, mapped onto model frames."""

    root: str
    root_frame: int
    joints: list[TreeJoint]
    skipped: list[str] = field(default_factory=list)   # URDF links the model has no frame of

    @classmethod
    def from_urdf(cls, urdf: str, system: FreeFloatingManipulator) -> LinkTree:
        """The tree of URDF text ``urdf`` (the published robot_description) on ``system``.

        Links are the model's BODY frames of the same name; a URDF link without one (none in the
        shipped models) is left out with everything below it, and listed in ``skipped``.
        """
        model = system.model
        root_xml = ET.fromstring(urdf)

        def body(name: str) -> int | None:
            fid = model.getFrameId(name, pin.FrameType.BODY)
            return fid if fid < len(model.frames) else None

        children = {j.find('child').get('link') for j in root_xml.iter('joint')
                    if j.find('child') is not None}
        roots = [lk.get('name') for lk in root_xml.iter('link') if lk.get('name') not in children]
        if len(roots) != 1 or body(roots[0]) is None:
            raise ValueError(f'robot_description: expected one root link that the model has, '
                             f'got {roots}')
        joints, skipped = [], []
        reached = {roots[0]}
        pending = [j for j in root_xml.iter('joint')
                   if j.find('parent') is not None and j.find('child') is not None]
        while pending:                               # parents before children
            progress = False
            for j in list(pending):
                parent, child = j.find('parent').get('link'), j.find('child').get('link')
                if parent not in reached:
                    continue
                pending.remove(j)
                progress = True
                fid = body(child)
                if fid is None:
                    skipped.append(child)
                    continue
                reached.add(child)
                joints.append(TreeJoint(j.get('name'), parent, child, j.get('type') == 'fixed',
                                        body(parent), fid))
            if not progress:
                skipped += [j.find('child').get('link') for j in pending]
                break
        return cls(roots[0], body(roots[0]), joints, skipped)

    def static_transforms(self, system: FreeFloatingManipulator
                          ) -> list[tuple[str, str, pin.SE3]]:
        """``(parent, child, T)`` of the fixed joints (configuration independent)."""
        frames = system.model.frames
        return [(j.parent, j.child,
                 frames[j.parent_frame].placement.inverse() * frames[j.child_frame].placement)
                for j in self.joints if j.fixed]

    def moving_transforms(self, system: FreeFloatingManipulator, q_m: np.ndarray,
                          base: pin.SE3, inertial: str = 'inertial'
                          ) -> list[tuple[str, str, pin.SE3]]:
        """``(parent, child, T)`` of inertial -> root link and every movable joint at ``q_m``.

        Uses a data object of its own (no state shared with the analysis).
        """
        model = system.model
        data = model.createData()
        pin.framesForwardKinematics(model, data, system.configuration(q_m, base))
        out = [(inertial, self.root, data.oMf[self.root_frame].copy())]
        out += [(j.parent, j.child, data.oMf[j.parent_frame].actInv(data.oMf[j.child_frame]))
                for j in self.joints if not j.fixed]
        return out
