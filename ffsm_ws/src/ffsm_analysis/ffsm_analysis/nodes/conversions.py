"""Conversion between ``ffsm_msgs`` messages and the numerical core (no rclpy here).

The shared message primitives (durations, poses, finite lists), the constraint-limit messages
and the result conversions (core -> msg).  Requests (msg ->
:class:`~ffsm_analysis.scenario.problem.
Problem` and the request checks) are in :mod:`ffsm_analysis.nodes.requests`.  Every validation
error is a ``RequestError`` whose message names the offending field.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, ClassVar

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Inertia, Pose, Quaternion, Transform, Twist
import numpy as np
import pinocchio as pin
from trajectory_msgs.msg import (
    JointTrajectory,
    JointTrajectoryPoint,
    MultiDOFJointTrajectory,
    MultiDOFJointTrajectoryPoint,
)

from ffsm_analysis.capacity.mlcc import MlccResult as CoreMlcc
from ffsm_analysis.model.errors import FfsmError, InputError
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.constraints import ConstraintKind, ConstraintLimits, index_name
from ffsm_analysis.motion.tracking import TrackingResult, TrackingTask
from ffsm_analysis.motion.trajectory import EeTrajectory
from ffsm_analysis.nodes.bounds import RequestBounds
from ffsm_analysis.nodes.constraint_msgs import (
    UNBOUNDED_MARGIN,
    binding_to_msg,
    margins_to_msg,
)
from ffsm_msgs.msg import (
    BindingConstraint,
    ConstraintCapacity,
    FeasibilityResult,
    MlccResult,
    MotionPlan,
)

if TYPE_CHECKING:
    from ffsm_analysis.study.sweeps import SweepResult


class RequestError(InputError):
    """A request field is invalid; the message names it."""


UNBOUNDED = RequestBounds(max_particles=2**32, max_generations=2**32, max_workers=2**16,
                          max_configurations=2**32, max_lambda_grid_points=2**32,
                          max_ik_iterations=2**32, min_ik_tolerance=1e-300,
                          min_search_step=1e-300, max_search_refinements=60,
                          max_search_evaluations=2**62, max_task_samples=2**62,
                          max_polynomial_degree=2**16, max_trajectory_points=2**32,
                          max_lambda_upper=1e300, max_durations=2**32,
                          max_time_optimal_grid_points=2**32,
                          max_service_seconds=1e300,
                          max_job_seconds=1e300)


class IkFailed(FfsmError, RuntimeError):
    """The initial configuration could not be solved by IK."""

    category: ClassVar[str] = 'ik_failed'


# --- scalars and poses -------------------------------------------------------------------------
def duration_to_sec(d: Duration) -> float:
    """builtin_interfaces/Duration -> seconds."""
    return float(d.sec) + 1e-9 * float(d.nanosec)


def sec_to_duration(t: float) -> Duration:
    """Seconds -> builtin_interfaces/Duration (floor to the nanosecond)."""
    sec = math.floor(t)
    return Duration(sec=int(sec), nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def _finite_list(values: Any, field: str, n: int | None = None) -> np.ndarray:
    if n is not None and len(values) != n:          # before converting: an 80 MB list is cheap
        raise RequestError(f'{field}: expected {n} values, got {len(values)}')
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise RequestError(f'{field}: values must be finite (got NaN or inf)')
    return arr


def quaternion_to_matrix(q: Quaternion, field: str) -> np.ndarray:
    """Unit quaternion -> rotation matrix (rejects NaN and a zero quaternion)."""
    v = _finite_list([q.x, q.y, q.z, q.w], field)
    norm = float(np.linalg.norm(v))
    if abs(norm - 1.0) > 1e-3:
        raise RequestError(f'{field}: quaternion must have unit norm, got norm {norm:.6g}')
    return pin.Quaternion(v[3], v[0], v[1], v[2]).normalized().toRotationMatrix()


def pose_to_se3(p: Pose, field: str) -> pin.SE3:
    """geometry_msgs/Pose -> pin.SE3."""
    t = _finite_list([p.position.x, p.position.y, p.position.z], f'{field}.position')
    return pin.SE3(quaternion_to_matrix(p.orientation, f'{field}.orientation'), t)


def se3_to_pose(m: pin.SE3) -> Pose:
    """pin.SE3 -> geometry_msgs/Pose."""
    out = Pose()
    out.position.x, out.position.y, out.position.z = (float(v) for v in m.translation)
    q = pin.Quaternion(m.rotation)
    out.orientation = Quaternion(x=float(q.x), y=float(q.y), z=float(q.z), w=float(q.w))
    return out


def se3_to_transform(m: pin.SE3) -> Transform:
    """pin.SE3 -> geometry_msgs/Transform."""
    p = se3_to_pose(m)
    out = Transform(rotation=p.orientation)
    out.translation.x, out.translation.y, out.translation.z = (p.position.x, p.position.y,
                                                               p.position.z)
    return out


def transform_to_pose(t: Transform) -> Pose:
    """geometry_msgs/Transform -> geometry_msgs/Pose (the same numbers)."""
    out = Pose(orientation=t.rotation)
    out.position.x, out.position.y, out.position.z = (t.translation.x, t.translation.y,
                                                      t.translation.z)
    return out


def _optional(seq: Any, field: str) -> Any:
    if len(seq) > 1:
        raise RequestError(f'{field}: at most one element (empty = default), got {len(seq)}')
    return seq[0] if len(seq) else None


# --- trajectories ------------------------------------------------------------------------------
def trajectory_to_msg(traj: EeTrajectory, name: str) -> MultiDOFJointTrajectory:
    """EeTrajectory -> ``TaskDefinition.ee_trajectory`` (inertial; see trajectory_from_msg)."""
    out = MultiDOFJointTrajectory(joint_names=[name])
    out.header.frame_id = 'inertial'
    for i in range(traj.times.size):
        vel = []
        if traj.velocities is not None:
            tw = Twist()
            tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in traj.velocities[i, :3])
            tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in traj.velocities[i, 3:])
            vel = [tw]
        out.points.append(MultiDOFJointTrajectoryPoint(
            transforms=[se3_to_transform(traj.pose(i))], velocities=vel,
            time_from_start=sec_to_duration(float(traj.times[i]))))
    return out


def require_bounded(limits: ConstraintLimits, joint_names: list[str]) -> ConstraintLimits:
    """The MLCC needs a rate and a torque limit for every joint (the paper's Eqs. 18-19).

    Unbounded values (URDF placeholders, no ``<limit>``) must come from the scenario or the
    request: refused with the field and the joint, never treated as 0.
    """
    for name in ('qdot_max', 'tau_min', 'tau_max'):
        vals = getattr(limits, name)
        bad = [j for j, v in zip(joint_names, vals, strict=True) if not math.isfinite(v)]
        if bad:
            raise RequestError(f'limits.{name}: joints {bad} have no limit in the model (missing '
                               'or a placeholder); give one in the request or the scenario')
    return limits


def check_joint_values(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, field: str,
                       joint_names: list[str]) -> np.ndarray:
    """Joint values must be finite and inside [q_min, q_max]; the error names the joint."""
    for i, v in enumerate(q):
        if not (math.isfinite(v) and q_min[i] <= v <= q_max[i]):
            raise RequestError(f'{field}: joint {joint_names[i]!r} = {v:.6g} rad is outside '
                               f'its limits [{q_min[i]:.6g}, {q_max[i]:.6g}] rad')
    return q




# --- results -----------------------------------------------------------------------------------
def _f(x: float) -> float:
    """A finite float for a message (no NaN/inf ever leaves the node: non-finite -> 0)."""
    return float(x) if math.isfinite(x) else 0.0


def _fl(xs: Any) -> list[float]:
    return [_f(float(x)) for x in np.ravel(xs)]


def motion_to_msg(res: TrackingResult, joint_names: list[str], frame_id: str = 'inertial',
                  stride: int = 1) -> MotionPlan:
    """Joint and base trajectories of a run (every ``stride``-th sample plus the last)."""
    idx = list(range(0, res.times.size, max(1, stride)))
    if idx[-1] != res.times.size - 1:
        idx.append(res.times.size - 1)
    jt = JointTrajectory(joint_names=list(joint_names))
    jt.header.frame_id = frame_id
    bt = MultiDOFJointTrajectory(joint_names=['base'])
    bt.header.frame_id = frame_id
    vb = res.base_velocity()
    for i in idx:
        stamp = sec_to_duration(float(res.times[i]))
        jt.points.append(JointTrajectoryPoint(
            positions=_fl(res.q[i]), velocities=_fl(res.qdot[i]),
            accelerations=_fl(res.qddot[i]), effort=_fl(res.tau[i]), time_from_start=stamp))
        b = res.base[i]
        tf = Transform()
        tf.translation.x, tf.translation.y, tf.translation.z = _fl(b[:3])
        tf.rotation = Quaternion(x=_f(b[3]), y=_f(b[4]), z=_f(b[5]), w=_f(b[6]))
        tw = Twist()
        tw.linear.x, tw.linear.y, tw.linear.z = _fl(vb[i, :3])
        tw.angular.x, tw.angular.y, tw.angular.z = _fl(vb[i, 3:])
        bt.points.append(MultiDOFJointTrajectoryPoint(transforms=[tf], velocities=[tw],
                                                      time_from_start=stamp))
    err = res.ee_error[idx]
    return MotionPlan(joint_trajectory=jt, base_trajectory=bt,
                      ee_position_error=_fl(err[:, 0]), ee_orientation_error=_fl(err[:, 1]),
                      base_attitude_euler=_fl(res.base_euler[idx]),
                      wheel_momentum=(_fl(res.wheel_momentum[idx])
                                      if res.wheel_momentum is not None else []),
                      wheel_torque=(_fl(res.wheel_torque[idx])
                                    if res.wheel_torque is not None else []),
                      complete=bool(res.complete), feasible=bool(res.feasible))


def inertia_to_msg(mass: float, com: np.ndarray, inertia: np.ndarray) -> Inertia:
    """Mass, CoM and 3x3 inertia -> geometry_msgs/Inertia."""
    out = Inertia(m=float(mass))
    out.com.x, out.com.y, out.com.z = (float(v) for v in com)
    out.ixx, out.ixy, out.ixz = float(inertia[0, 0]), float(inertia[0, 1]), float(inertia[0, 2])
    out.iyy, out.iyz, out.izz = float(inertia[1, 1]), float(inertia[1, 2]), float(inertia[2, 2])
    return out


class NonFiniteResult(FfsmError, RuntimeError):
    """A result quantity is NaN or infinite: reported as an error, never as 0 (issue #25)."""


def require_finite(**values: float) -> None:
    """Raise :class:`NonFiniteResult` naming every non-finite result quantity."""
    bad = [k for k, v in values.items() if not math.isfinite(float(v))]
    if bad:
        raise NonFiniteResult(f'result: {", ".join(bad)} not finite (numerical failure; the '
                              'motion passed a singular configuration?)')


def capacity_to_msg(cap: Any, joint_names: list[str]) -> ConstraintCapacity:
    """capacity.FamilyCapacity -> ConstraintCapacity."""
    return ConstraintCapacity(kind=int(cap.kind), kind_name=cap.name,
                              lambda_limit=_f(cap.lambda_limit), binds=bool(cap.binds),
                              index=int(cap.index),
                              name=(getattr(cap, 'label', '')
                                    or index_name(cap.kind, int(cap.index), joint_names)),
                              time=_f(cap.time))


def mlcc_to_msg(res: CoreMlcc, task: TrackingTask, payload: Payload, joint_names: list[str],
                include_motion: bool) -> MlccResult:
    """Core MLCC result -> MlccResult message (with the capacity breakdown if computed).

    The result's own quantities must be finite (:class:`NonFiniteResult` otherwise); only
    fields that mean "none" (a binding of kind NONE, a family that never binds) become 0.
    """
    require_finite(lambda_max=res.lambda_max, payload_mass=res.payload_mass,
                   tau_max=res.tau_max, phi_b_max=res.phi_b_max)
    out = MlccResult(error_code=MlccResult.NONE, competent=bool(res.competent),
                     lambda_max=_f(res.lambda_max), lambda_upper=_f(res.lambda_upper),
                     payload_mass=_f(res.payload_mass), summary=res.summary(joint_names),
                     tau_max=_f(res.tau_max), phi_b_max=_f(res.phi_b_max),
                     q_ini=np.asarray(task.q_ini, float).tolist(),
                     evaluations=int(res.evaluations),
                     compute_time=sec_to_duration(res.compute_time))
    out.payload_inertia = inertia_to_msg(res.payload_mass, payload.com, res.payload_inertia)
    out.payload_frame = payload.frame
    out.binding = binding_to_msg(res.binding, joint_names)
    out.margins = margins_to_msg(res.motion)
    out.wheel_momentum_peak = _fl(res.wheel_momentum_peak)
    out.family_limits = [capacity_to_msg(c, joint_names) for c in res.family_limits or ()]
    if res.singularity is not None:
        out.min_singular_value = _f(res.singularity.min_singular_value)
        out.min_singular_value_time = _f(res.singularity.time)
        out.near_singular = bool(res.singularity.near_singular)
    if include_motion:
        out.motion = motion_to_msg(res.motion, joint_names)
    return out


def feasibility_to_msg(res: TrackingResult, lam: float, payload: Payload,
                       joint_names: list[str], include_motion: bool) -> FeasibilityResult:
    """Feasibility run -> FeasibilityResult message (non-finite peaks: an error)."""
    if res.violation is None or res.violation.kind != ConstraintKind.SINGULARITY:
        require_finite(tau_max=res.tau_max, phi_b_max=res.phi_b_max)
    out = FeasibilityResult(error_code=FeasibilityResult.NONE, feasible=bool(res.feasible),
                            payload_lambda=_f(lam), payload_mass=_f(payload.mass_of(lam)),
                            payload_frame=payload.frame, tau_max=_f(res.tau_max),
                            phi_b_max=_f(res.phi_b_max))
    v = res.violation
    out.first_violation = binding_to_msg(v, joint_names) if v else BindingConstraint()
    out.margins = margins_to_msg(res)
    out.wheel_momentum_peak = _fl(res.wheel_momentum_peak)
    if include_motion:
        out.motion = motion_to_msg(res, joint_names)
    return out


def sweep_to_result(r: SweepResult, out: Any) -> Any:
    """Configuration sweep -> the fields of an ``AnalyzeCapacity.Result`` ``out`` (returned).

    ``lambda_max``: one per solved configuration (0 if incompetent), ``interval_lower`` /
    ``interval_upper``: the attainable lambda_max ranges, ``configurations_done``: solved plus
    IK failures.
    """
    out.lambda_max = [_f(c.lambda_max) for c in r.configurations]
    out.interval_lower = [_f(lo) for lo, _ in r.attainable]
    out.interval_upper = [_f(hi) for _, hi in r.attainable]
    out.configurations_done = len(r.configurations) + r.ik_failures
    return out


def _limit(x: float) -> float:
    """A joint limit for a message: unbounded (+-inf) -> +-float64 max, as the margins."""
    return math.copysign(UNBOUNDED_MARGIN, x) if math.isinf(x) else _f(x)


def describe_to_response(s: Any, response: Any) -> Any:
    """:class:`~.describe.RobotSummary` -> the fields of a DescribeRobot response."""
    from ffsm_msgs.msg import JointDescription

    response.error_code = 0
    response.scenario, response.model_source = s.scenario, s.model_source
    response.joints = [JointDescription(
        name=j.name, type=j.type, child_link=j.child_link,
        **{k: _limit(v) for k, v in j.limits.items()},
        **{f'{k}_source': v for k, v in j.sources.items()}, unbounded=bool(j.unbounded))
        for j in s.joints]
    response.frame_names = list(s.frame_names)
    response.link_names = list(s.link_names)
    response.link_masses = _fl(s.link_masses)
    response.base_mass, response.arm_mass = _f(s.base_mass), _f(s.arm_mass)
    response.payload_mass = _f(s.payload_mass)
    response.payload_frame, response.last_link_frame = s.payload_frame, s.last_link_frame
    if hasattr(response, 'payload_com_inertial'):     # DescribeRobot.srv fields of issue #35
        response.payload_com_last_link = [float(v) for v in s.payload_com_last_link]
        response.payload_inertia_last_link = [float(v) for v in
                                              np.ravel(s.payload_inertia_last_link)]
        response.payload_com_inertial = [float(v) for v in s.payload_com_inertial]
        response.payload_inertia_inertial = [float(v) for v in
                                             np.ravel(s.payload_inertia_inertial)]
    response.end_effector_frame = s.end_effector_frame
    response.q = _fl(s.q)
    response.configuration = s.configuration
    response.base_pose = se3_to_pose(s.base_pose)
    response.ee_pose = se3_to_pose(s.ee_pose)
    response.ee_pose_vector = _fl(s.ee_pose_vector)
    response.euler_convention = s.euler_convention
    response.warnings = list(s.warnings)
    geo = s.geometry
    if geo is not None:                      # issue #30: the collision scene
        response.collision_objects, response.collision_pairs = list(geo.objects), list(geo.pairs)
        response.min_clearance, response.min_clearance_pair = (_f(geo.min_clearance),
                                                               geo.min_clearance_pair)
        response.named_configurations = list(geo.named)
        response.named_min_clearance = [_f(d) for d, _ in geo.named.values()]
        response.named_min_clearance_pair = [p for _, p in geo.named.values()]
    return response

