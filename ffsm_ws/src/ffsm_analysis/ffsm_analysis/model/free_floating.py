"""Free-floating kinematics and dynamics (Eqs. 1-5): generalized Jacobian, base motion, ID.

Coordinates.  The full Pinocchio configuration is ``q = [p_b (3), quat_b (x, y, z, w), q_m (n)]``
with the base position in the inertial frame.  Pinocchio's free-flyer velocity
``v = [v_b, w_b, qdot]`` has the base twist in the LOCAL base frame (linear velocity of the base
frame origin, expressed in the base frame).  The paper's quantities are inertial: with
``X = blockdiag(R_b, R_b)``, ``xdot_b(inertial) = X v_b(local)``.  Everything this module returns
is labelled: ``*_local`` for Pinocchio's base coordinates, otherwise inertial.  Spatial vectors are
``[linear; angular]``.  Gravity is zero (orbital free flight).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
import threading

import numpy as np
import pinocchio as pin
from scipy.linalg import cho_factor, cho_solve

from ffsm_analysis.model.description import EE_FRAME
from ffsm_analysis.model.geometry import CollisionScene, GeometryError, build_scene
from ffsm_analysis.model.payload import Payload, PayloadError, composite_body

MAX_FRAME_CHOICES = 8     # frame names listed in an error message

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class GeneralizedJacobian:
    """Eqs. 1-4 at one configuration (all velocities inertial unless ``_local``)."""

    j_b: np.ndarray        # 6x6, EE twist per inertial base twist
    j_m: np.ndarray        # 6xn, EE twist per joint rate with the base fixed
    h_b: np.ndarray        # 6x6, base inertia matrix (momentum about base origin, inertial axes)
    h_bm: np.ndarray       # 6xn, coupling inertia matrix
    j_star: np.ndarray     # 6xn, J* = J_m - J_b H_b^-1 H_bm (Eq. 3)
    j_bm: np.ndarray       # 6xn, J_bm = -H_b^-1 H_bm, inertial base twist per joint rate (Eq. 4)
    j_bm_local: np.ndarray  # 6xn, the same in Pinocchio's local base coordinates


class FreeFloatingManipulator:
    """A free-floating base + n-joint arm + payload fused with the last link (Section 2)."""

    def __init__(self, model: pin.Model, ee_frame: str = EE_FRAME,
                 unbounded: np.ndarray | None = None,
                 joint_types: list[str] | None = None) -> None:
        if model.joints[1].shortname() != 'JointModelFreeFlyer':
            raise ValueError('model: the root joint must be a JointModelFreeFlyer')
        self.model = model.copy()
        self.model.gravity = pin.Motion.Zero()
        self._local = threading.local()    # one pin.Data per thread (see ``data``)
        self.n = self.model.nv - 6
        self.ee_id = self.model.getFrameId(ee_frame)
        if self.ee_id >= len(self.model.frames):
            raise ValueError(f'model: no frame {ee_frame!r}')
        self.last_joint = self.model.frames[self.ee_id].parentJoint
        self.link_inertia = self.model.inertias[self.last_joint].copy()
        self.joint_names = [self.model.names[j] for j in range(2, self.model.njoints)]
        self.q_min = self.model.lowerPositionLimit[7:].copy()
        self.q_max = self.model.upperPositionLimit[7:].copy()
        self.qdot_max = self.model.velocityLimit[6:].copy()
        self.tau_max = self.model.effortLimit[6:].copy()
        # Revolute joints wrap by 2 pi (IK); unbounded ones (continuous / placeholder limits)
        # have no joint-angle constraint, [q_min, q_max] = [-pi, pi] is their wrap/PSO range.
        self.revolute = np.array([self.model.joints[j].shortname().startswith('JointModelR')
                                  for j in range(2, self.model.njoints)], dtype=bool)
        self.unbounded = (np.zeros(self.n, dtype=bool) if unbounded is None
                          else np.asarray(unbounded, dtype=bool).copy())
        # The model's own joint types ('revolute', 'continuous', 'prismatic'; a URDF's
        # continuous joints are revolute ones with an unbounded angle here).
        self.joint_types = (list(joint_types) if joint_types else
                            ['revolute' if r else 'prismatic' for r in self.revolute])
        self.payload_lambda = 0.0
        self._composites: dict[bytes, pin.Inertia] = {}
        self.ee_frame_name = self._named_like(self.ee_id)
        self._geometry: CollisionScene | None = None
        # Why the scenario's collision scene could not be built (a mesh not found, ...): the
        # analysis without clearance is unaffected; using the geometry raises this error.
        self.geometry_error = ''

    # --- collision geometry (issue #30) ----------------------------------------------------
    @property
    def geometry(self) -> CollisionScene:
        """The collision scene (:mod:`ffsm_analysis.model.geometry`).

        Set by the scenario (URDF collision elements, spacecraft body, obstacles); without one,
        capsules along the chain (built on first use).
        """
        if self.geometry_error:
            raise GeometryError(self.geometry_error)
        if self._geometry is None:
            self._geometry = build_scene(self)
        return self._geometry

    @geometry.setter
    def geometry(self, scene: CollisionScene) -> None:
        self._geometry, self.geometry_error = scene, ''

    def collision_scene(self, payload: Payload | None = None) -> CollisionScene:
        """The collision scene with ``payload``'s shape (if it has one) on the last link."""
        shape = getattr(payload, 'shape', None) if payload is not None else None
        if shape is None:
            return self.geometry
        return self.geometry.with_payload(shape, pin.SE3(payload.rotation, payload.com))

    @property
    def data(self) -> pin.Data:
        """The ``pin.Data`` of ``model`` for the calling thread (built on its first use).

        Two threads (a service and a goal screening, say) never share one: a ``pin.Data`` is a
        scratch space every algorithm overwrites, so a shared one mixes their results.
        """
        data = getattr(self._local, 'data', None)
        if data is None:
            data = self._local.data = self.model.createData()
        return data

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state['_local']                # per-thread scratch: built again where it is used
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._local = threading.local()

    def with_payload(self, payload: Payload | None, lam: float = 1.0
                     ) -> FreeFloatingManipulator:
        """A private copy holding ``payload`` fused at ``lam`` (Eq. 5); ``self`` is not written.

        Its own ``pin.Model`` copy (last link fused) and its own ``pin.Data``; everything else
        (frames, limits, names) is shared read-only.  For analyses of the system with a payload
        (inverse dynamics, J*, momentum) that may run beside others on the same system: unlike
        :meth:`set_payload`, which writes the shared ``model``.
        """
        out = copy.copy(self)
        out.model = self.model.copy()
        out.model.inertias[self.last_joint] = self.fused_last_link(payload, lam)
        out.payload_lambda = lam if payload is not None else 0.0
        return out

    # --- frames ----------------------------------------------------------------------------
    def body_name(self, joint: int) -> str:
        """Name of the rigid body joint ``joint`` moves: its link (URDF child link), or the joint.

        With fixed joints merged, the body also holds the links fixed to that link.
        """
        for f in self.model.frames:
            if (f.parentJoint == joint and f.type == pin.FrameType.BODY
                    and f.placement.isIdentity(1e-12)):
                return f.name
        return self.model.names[joint]

    @property
    def last_link_frame(self) -> str:
        """The last link Sigma_n: the body the payload is fused with (Eq. 5)."""
        return self.body_name(self.last_joint)

    def _named_like(self, frame_id: int) -> str:
        """A user-facing name of frame ``frame_id``: a link (or other frame) at the same place.

        The analysis' end-effector frame is an operational frame ``ee``; a URDF's own frame of
        the same joint and placement (the link the user named) is preferred.
        """
        ref = self.model.frames[frame_id]
        same = [f for i, f in enumerate(self.model.frames)
                if i != frame_id and f.parentJoint == ref.parentJoint
                and f.placement.isApprox(ref.placement, 1e-12)]
        for f in same:
            if f.type == pin.FrameType.BODY:
                return f.name
        return same[0].name if same else ref.name

    def frames_on_last_link(self) -> list[str]:
        """Names of the frames rigidly attached to the last link (valid payload frames)."""
        out: list[str] = []
        for f in self.model.frames:
            if f.parentJoint == self.last_joint and f.name not in out:
                out.append(f.name)
        return out

    def frame_in_last_link(self, name: str, field: str = 'payload.frame') -> pin.SE3:
        """Pose of model frame ``name`` in Sigma_n; the frame must be fixed to the last link."""
        choices = self.frames_on_last_link()
        listed = choices[:MAX_FRAME_CHOICES] + (
            [f'... {len(choices) - MAX_FRAME_CHOICES} more'] if len(choices) > MAX_FRAME_CHOICES
            else [])
        hint = f'; frames on the last link: {listed}'
        if not name or not self.model.existFrame(name):
            raise PayloadError(f'{field}: no frame {name!r} in the model{hint}')
        frame = self.model.frames[self.model.getFrameId(name)]
        j = frame.parentJoint
        if j == 0:
            raise PayloadError(f'{field}: {name!r} is the inertial frame, not a frame on the '
                               f'last link{hint}')
        if j == 1:
            raise PayloadError(f'{field}: {name!r} is on the base, not on the last link{hint}')
        if j != self.last_joint:
            raise PayloadError(f'{field}: frame {name!r} moves with joint '
                               f'{self.model.names[j]!r}, not rigidly with the last link (joint '
                               f'{self.model.names[self.last_joint]!r}){hint}')
        return frame.placement.copy()

    def payload_in_last_link(self, payload: Payload, frame: str = '',
                             field: str = 'payload.frame') -> Payload:
        """``payload`` whose ``com``/``rotation`` are given in model frame ``frame`` -> Sigma_n.

        Empty ``frame``: the last link itself.  The result records the frame name (``frame``).
        """
        name = frame or self.last_link_frame
        return payload.expressed_in(self.frame_in_last_link(name, field), name)

    # --- payload (Eq. 5) -------------------------------------------------------------------
    def fused_last_link(self, payload: Payload | None, lam: float = 1.0) -> pin.Inertia:
        """The last link's spatial inertia with ``payload`` fused at ``lam`` (Eq. 5), in Sigma_n.

        The bare link (a copy) without a payload or at zero mass.  Nothing is written: a
        tracking run takes this body as an input (its workspace's model holds it,
        :class:`~ffsm_analysis.motion.backend.RunData`), so the shared ``model`` stays as loaded.
        """
        inertia = None if payload is None else payload.inertia_of(lam)
        if inertia is None:
            return self.link_inertia.copy()
        # The composite body (Eq. 5, validated) depends only on the payload's spatial inertia
        # at lam: a line search revisits the same values, so it is kept by value.
        key = inertia.toDynamicParameters().tobytes()
        body = self._composites.get(key)
        if body is None:
            li = self.link_inertia
            body = composite_body(li.mass, li.lever, li.inertia, inertia.mass, inertia.lever,
                                  inertia.inertia)
            if len(self._composites) >= 512:
                self._composites.clear()
            self._composites[key] = body
        return body

    def set_payload(self, payload: Payload | None, lam: float = 1.0) -> None:
        """Fuse ``payload`` at coefficient ``lam`` into this system's ``model`` (no rebuild).

        For scripts on a system of their own (momentum, inverse dynamics of a recorded motion);
        not safe beside another thread using the system.  The library never calls it: tracking
        runs take the payload as an input (:meth:`fused_last_link`), other analyses a private
        copy (:meth:`with_payload`), so ``model`` stays as loaded.
        """
        self.model.inertias[self.last_joint] = self.fused_last_link(payload, lam)
        self.payload_lambda = lam if payload is not None else 0.0

    # --- configuration helpers -------------------------------------------------------------
    def configuration(self, q_m: np.ndarray, base: pin.SE3 | None = None) -> np.ndarray:
        """Full configuration from arm angles and the base pose (default: identity)."""
        base = pin.SE3.Identity() if base is None else base
        return np.r_[pin.SE3ToXYZQUAT(base), np.asarray(q_m, dtype=float)]

    @staticmethod
    def base_pose(q: np.ndarray) -> pin.SE3:
        """Base pose in the inertial frame."""
        return pin.XYZQUATToSE3(q[:7])

    def ee_pose(self, q: np.ndarray) -> pin.SE3:
        """End-effector pose Sigma_E in the inertial frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.ee_id].copy()

    def ee_pose_fixed_base(self, q_m: np.ndarray, base: pin.SE3 | None = None) -> pin.SE3:
        """End-effector pose for arm angles ``q_m`` with the base held at ``base``."""
        return self.ee_pose(self.configuration(q_m, base))

    # --- kinematics (Eqs. 1-4) -------------------------------------------------------------
    def ee_jacobian(self, q: np.ndarray) -> np.ndarray:
        """6 x (6+n) EE Jacobian, rows [v_e; w_e] inertial, columns Pinocchio's v (local base)."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.ee_id, LWA)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix (symmetric), Pinocchio coordinates."""
        return pin.crba(self.model, self.data, q)

    def generalized_jacobian(self, q: np.ndarray) -> GeneralizedJacobian:
        """J_b, J_m, H_b, H_bm, J* and J_bm of Eqs. 1-4, base velocities inertial."""
        m = self.mass_matrix(q)
        j = self.ee_jacobian(q)
        rb = self.base_pose(q).rotation
        x = np.zeros((6, 6))
        x[:3, :3] = rb
        x[3:, 3:] = rb
        j_b_local, j_m = j[:, :6], j[:, 6:]
        m_b, m_bm = m[:6, :6], m[:6, 6:]
        j_bm_local = -cho_solve(cho_factor(m_b), m_bm)
        return GeneralizedJacobian(
            j_b=j_b_local @ x.T, j_m=j_m.copy(), h_b=x @ m_b @ x.T, h_bm=x @ m_bm,
            j_star=j_m + j_b_local @ j_bm_local, j_bm=x @ j_bm_local, j_bm_local=j_bm_local)

    def base_velocity_local(self, q: np.ndarray, qdot: np.ndarray,
                            momentum: np.ndarray | None = None) -> np.ndarray:
        """Base twist (Pinocchio local coordinates) from momentum conservation.

        ``momentum`` is the system's ``[linear; angular]`` momentum about the system CoM with
        inertial axes (None: zero, Eq. 2).  Solves ``A_g [v_b; qdot] = h`` for ``v_b``.
        """
        if momentum is None:
            m = self.mass_matrix(q)
            return -np.linalg.solve(m[:6, :6], m[:6, 6:] @ qdot)
        ag = pin.computeCentroidalMap(self.model, self.data, q)
        return np.linalg.solve(ag[:, :6], np.asarray(momentum) - ag[:, 6:] @ qdot)

    def velocity(self, q: np.ndarray, qdot: np.ndarray,
                 momentum: np.ndarray | None = None) -> np.ndarray:
        """Full Pinocchio velocity ``[v_b(local); qdot]`` consistent with the momentum."""
        return np.r_[self.base_velocity_local(q, qdot, momentum), qdot]

    def centroidal_momentum(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """System momentum ``[linear; angular]`` about the CoM, inertial axes."""
        return pin.computeCentroidalMomentum(self.model, self.data, q, v).vector.copy()

    def center_of_mass(self, q: np.ndarray) -> np.ndarray:
        """System centre of mass in the inertial frame."""
        return pin.centerOfMass(self.model, self.data, q).copy()

    # --- dynamics --------------------------------------------------------------------------
    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray,
                         qddot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Free-floating inverse dynamics with zero base wrench.

        Returns ``(tau, a_b_local)``: joint torques (N m) and the base spatial acceleration
        (Pinocchio local coordinates) solved from ``M_b a_b + M_bm qddot + h_b = 0``.
        """
        m = pin.crba(self.model, self.data, q)
        h = pin.nonLinearEffects(self.model, self.data, q, v)
        a_b = -np.linalg.solve(m[:6, :6], m[:6, 6:] @ qddot + h[:6])
        tau = m[6:, :6] @ a_b + m[6:, 6:] @ qddot + h[6:]
        return tau, a_b

    def base_reaction(self, q: np.ndarray, v: np.ndarray, a_b_local: np.ndarray) -> np.ndarray:
        """Wrench ``[force; torque]`` the arm exerts on the base (about the base origin, inertial).

        It equals the base body's Newton-Euler inertial wrench ``I_b a_b + v_b x* I_b v_b``.
        """
        ib = self.model.inertias[1]
        vb = pin.Motion(v[:6])
        f = ib * pin.Motion(a_b_local) + vb.cross(ib * vb)
        rb = self.base_pose(q).rotation
        return np.r_[rb @ f.linear, rb @ f.angular]

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations ``[a_b(local); qddot]`` for joint torques ``tau`` and no base wrench."""
        return pin.aba(self.model, self.data, q, v, np.r_[np.zeros(6), tau]).copy()
