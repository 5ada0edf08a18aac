"""Conversion between ``ffsm_msgs`` messages and the numerical core (no rclpy here).

Request fields left empty or zero take the scenario's configured default (see the .msg files).
Every validation error is a ``RequestError`` whose message names the offending field.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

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
from ffsm_analysis.capacity.mlcc import SearchSettings
from ffsm_analysis.capacity.time_optimal import DEFAULT_SAFETY, TimeOptimalSettings
from ffsm_analysis.model.payload import Payload, PayloadError
from ffsm_analysis.model.poses import displaced, pose_text
from ffsm_analysis.motion.attitude_control import BaseControl
from ffsm_analysis.motion.constraints import ConstraintKind, ConstraintLimits, index_name
from ffsm_analysis.motion.ik import solve_initial_configuration
from ffsm_analysis.motion.redundancy import SCHEMES
from ffsm_analysis.motion.tracking import TrackingMode, TrackingResult, TrackingTask
from ffsm_analysis.motion.tracking_modes import MODES
from ffsm_analysis.motion.trajectory import EeTrajectory, TaskError
from ffsm_analysis.nodes.bounds import RequestBounds
from ffsm_analysis.nodes.constraint_msgs import (
    UNBOUNDED_MARGIN,
    binding_to_msg,
    limits_from_msgs,
    margins_to_msg,
)
from ffsm_analysis.scenario.config import Scenario, base_control_of
from ffsm_msgs.msg import (
    BindingConstraint,
    ConstraintCapacity,
    FeasibilityResult,
    MlccResult,
    MotionPlan,
    TaskDefinition,
)

if TYPE_CHECKING:
    from ffsm_analysis.study.sweeps import SweepResult


class RequestError(ValueError):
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
MAX_PAYLOAD_MASS = 1.0e8          # kg; 240x the ISS: beyond that the input is a unit error
MAX_NAME_LENGTH = 256             # characters of a frame name in a request


class IkFailed(RuntimeError):
    """The initial configuration could not be solved by IK."""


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


# --- requests ----------------------------------------------------------------------------------
INERTIAL_FRAMES = ('', 'inertial')


def trajectory_from_msg(msg: MultiDOFJointTrajectory,
                        bounds: RequestBounds | None = None) -> EeTrajectory | None:
    """``TaskDefinition.ee_trajectory`` -> EeTrajectory (None when it has no points)."""
    field = 'task.ee_trajectory'
    pts = msg.points
    if not len(pts):
        return None
    (bounds or UNBOUNDED).count(len(pts), f'{field}.points', 'max_trajectory_points')
    if len(msg.joint_names) != 1:
        raise RequestError(f'{field}.joint_names: exactly one entry (the end effector), got '
                           f'{len(msg.joint_names)}')
    if msg.header.frame_id not in INERTIAL_FRAMES:
        raise RequestError(f'{field}.header.frame_id: poses are in the inertial frame; leave it '
                           f'empty or "inertial", got {msg.header.frame_id!r}')
    times, poses, vels = [], [], []
    with_vel = len(pts[0].velocities) > 0
    for i, p in enumerate(pts):
        where = f'{field}: point {i}'
        if len(p.transforms) != 1:
            raise RequestError(f'{where}: expected 1 transform, got {len(p.transforms)}')
        if len(p.accelerations):
            raise RequestError(f'{where}: accelerations are not supported (the interpolation '
                               'is cubic Hermite); leave them empty')
        if (len(p.velocities) > 0) != with_vel or len(p.velocities) > 1:
            raise RequestError(f'{where}: velocities: one per point for all points, or none')
        if p.time_from_start.sec < 0:
            raise RequestError(f'{where}: time_from_start must not be negative')
        tf = p.transforms[0]
        t = _finite_list([tf.translation.x, tf.translation.y, tf.translation.z],
                         f'{where} translation')
        r = quaternion_to_matrix(tf.rotation, f'{where} rotation')
        poses.append(pin.SE3(r, t))
        times.append(duration_to_sec(p.time_from_start))
        if with_vel:
            tw = p.velocities[0]
            vels.append(_finite_list([tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x,
                                      tw.angular.y, tw.angular.z], f'{where} velocity'))
    try:
        return EeTrajectory.from_poses(times, poses, np.array(vels) if with_vel else None)
    except TaskError as exc:
        raise RequestError(str(exc)) from exc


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


def time_optimal_settings(request: Any, samples: int,
                          bounds: RequestBounds | None = None) -> TimeOptimalSettings:
    """``TimeOptimalTiming`` request -> grid points and safety factor (checked).

    ``grid_points`` 0: every sample of the path, capped by ``max_time_optimal_grid_points`` and
    ``max_trajectory_points`` (the answer must be usable as a task); the timed motion is bounded
    by ``max_task_samples``.
    """
    b = bounds or UNBOUNDED
    g = int(request.grid_points)
    if g == 0:
        g = min(samples, b.max_time_optimal_grid_points, b.max_trajectory_points)
    b.count(g, 'grid_points', 'max_time_optimal_grid_points')
    b.count(g, 'grid_points', 'max_trajectory_points')
    f = float(request.safety) or DEFAULT_SAFETY
    return TimeOptimalSettings(grid_points=g, safety=f,
                               max_samples=b.max_task_samples).validated(
        b.max_time_optimal_grid_points)


def default_start(scenario: Scenario, base: pin.SE3) -> str:
    """Where the end effector of the default configuration is (for error messages)."""
    name = str(scenario.task_defaults.get('default_configuration', 'A'))
    sysm = scenario.system
    if name not in scenario.named_configurations:
        return 'describe_robot gives the end-effector pose of a configuration'
    data = sysm.model.createData()
    pin.framesForwardKinematics(sysm.model, data,
                                sysm.configuration(scenario.configuration(name), base))
    return f'the end effector of configuration {name!r} is at {pose_text(data.oMf[sysm.ee_id])}'


def _check_reach(scenario: Scenario, target: pin.SE3, base: pin.SE3, field: str,
                 start: pin.SE3 | None = None) -> None:
    """Reject a pose farther from joint 1 than the sum of the arm's link offsets.

    The message gives a reachable pose: the start pose ``start`` when known, else the end
    effector of the default configuration.
    """
    model = scenario.system.model
    reach = arm_reach(scenario)
    shoulder = base.act(model.jointPlacements[2].translation)
    dist = float(np.linalg.norm(target.translation - shoulder))
    if dist > reach * 1.001:
        hint = (f'the start pose is {pose_text(start)}' if start is not None
                else default_start(scenario, base))
        raise RequestError(f'{field}: unreachable, {dist:.3f} m from joint 1 but the arm reaches '
                           f'at most {reach:.3f} m ({hint})')


def resolve_q_ini(msg: TaskDefinition, scenario: Scenario, base: pin.SE3,
                  trajectory: EeTrajectory | None = None) -> np.ndarray:
    """q_ini from the request: explicit, named, IK from q_seed, or the default configuration.

    With a request's waypoint ``trajectory`` and no q_ini, the IK target is ee_pose_ini (which
    must then be the first waypoint) or else the first waypoint.
    """
    n = scenario.system.n
    if len(msg.q_ini):
        return _finite_list(msg.q_ini, 'task.q_ini', n)
    ee_ini = _optional(msg.ee_pose_ini, 'task.ee_pose_ini')
    if msg.named_configuration:
        try:
            return scenario.configuration(msg.named_configuration)
        except KeyError as exc:
            raise RequestError(str(exc.args[0])) from exc
    own_path = trajectory is not None and trajectory is not scenario.ee_trajectory
    if ee_ini is None and not len(msg.q_seed) and not own_path:
        return scenario.configuration(scenario.task_defaults.get('default_configuration', 'A'))
    target = (pose_to_se3(ee_ini, 'task.ee_pose_ini') if ee_ini
              else trajectory.pose(0) if trajectory is not None else scenario.ee_pose_ini)
    if trajectory is not None and ee_ini:
        try:
            trajectory.check_start(target, 'task.ee_pose_ini')
        except TaskError as exc:
            raise RequestError(str(exc)) from exc
    _check_reach(scenario, target, base, 'task.ee_pose_ini')
    sysm = scenario.system
    seed = (check_joint_values(_finite_list(msg.q_seed, 'task.q_seed', n), sysm.q_min,
                               sysm.q_max, 'task.q_seed', sysm.joint_names)
            if len(msg.q_seed)
            else scenario.configuration(scenario.task_defaults.get('default_configuration', 'A')))
    res = solve_initial_configuration(
        scenario.system, target, seed, base=base,
        tolerance=float(scenario.ik.get('tolerance', 1e-3)),
        max_iterations=int(scenario.ik.get('max_iterations', 100)))
    if not res.success:
        raise IkFailed(f'task.ee_pose_ini: inverse kinematics failed from task.q_seed: '
                       f'{res.message} (residual {res.residual_position:.3g} m) for the target '
                       f'{pose_text(target)}; {default_start(scenario, base)}')
    return res.q


def task_fields_from_msg(msg: TaskDefinition, scenario: Scenario,
                         bounds: RequestBounds | None = None) -> dict[str, Any]:
    """TrackingTask keyword fields other than q_ini, defaults filled in from the scenario."""
    names = list(msg.joint_names)
    if names and names != scenario.system.joint_names:
        raise RequestError(f'task.joint_names: must be empty or {scenario.system.joint_names}, '
                           f'got {names}')
    bp = _optional(msg.base_pose_ini, 'task.base_pose_ini')
    base = pose_to_se3(bp, 'task.base_pose_ini') if bp else scenario.base_pose_ini
    ee_des = _optional(msg.ee_pose_des, 'task.ee_pose_des')
    disp = _optional(msg.ee_displacement, 'task.ee_displacement')
    traj = trajectory_from_msg(msg.ee_trajectory, bounds)
    if disp is not None and (ee_des is not None or traj is not None):
        other = 'ee_pose_des' if ee_des is not None else 'ee_trajectory'
        raise RequestError(f'task.ee_displacement: exclusive with task.{other} (give the goal '
                           'one way)')
    displacement = pose_to_se3(disp, 'task.ee_displacement') if disp is not None else None
    if traj is not None:
        given = [n for n in ('total_time', 'accel_time', 'decel_time')
                 if duration_to_sec(getattr(msg, n)) != 0.0] + (['ee_pose_des'] if ee_des else [])
        if given:
            raise RequestError(f'task.ee_trajectory: exclusive with task.{given[0]} (the '
                               'trajectory defines the path and its timing)')
        for i in range(traj.times.size):
            _check_reach(scenario, traj.pose(i), base, f'task.ee_trajectory: point {i}')
    elif ee_des or displacement is not None:
        traj = None                 # an explicit goal replaces a scenario's default trajectory
    else:
        traj = scenario.ee_trajectory
        displacement = scenario.ee_displacement if traj is None else None
    goal = (pose_to_se3(ee_des, 'task.ee_pose_des') if ee_des
            else None if displacement is not None else scenario.ee_pose_des)
    d = scenario.task_defaults
    times = {}
    for name in ('total_time', 'accel_time', 'decel_time', 'control_period'):
        dur = getattr(msg, name)
        if dur.sec < 0:
            raise RequestError(f'task.{name}: must not be negative')
        t = duration_to_sec(dur)
        times[name] = t if t > 0.0 else float(d.get(name, 0.0) if traj is not None else d[name])
    (bounds or UNBOUNDED).samples(traj.duration if traj is not None else times['total_time'],
                                  times['control_period'])
    mode = int(msg.tracking_mode) or int(d.get('tracking_mode', 1))
    if mode not in MODES:
        raise RequestError(f'task.tracking_mode: unknown mode {mode} (0 or {sorted(MODES)})')
    final = _optional(msg.base_attitude_final, 'task.base_attitude_final')
    base_final = None
    if mode == TrackingMode.POSITION_BASE_ATTITUDE_PROFILE:
        base_final = (quaternion_to_matrix(final, 'task.base_attitude_final') if final
                      else base.rotation.copy())
    tracked = {TaskDefinition.TRACK_POSITION: 'position',
               TaskDefinition.TRACK_ORIENTATION: 'orientation'}.get(int(msg.tracked_quantity))
    if tracked is None:
        raise RequestError(f'task.tracked_quantity: unknown value {msg.tracked_quantity} '
                           '(0 position, 1 orientation)')
    momentum = (_finite_list(msg.initial_momentum, 'task.initial_momentum', 6)
                if len(msg.initial_momentum) else None)
    scheme = msg.redundancy_resolution or str(d.get('redundancy_resolution', 'min_norm'))
    if scheme not in SCHEMES:
        raise RequestError(f'task.redundancy_resolution: unknown scheme {scheme!r}; one of '
                           f'{list(SCHEMES)}')
    gain = float(msg.redundancy_gain) or float(d.get('redundancy_gain', 1.0))
    if not (math.isfinite(gain) and 0.0 <= gain <= 1.0):
        raise RequestError(f'task.redundancy_gain: must be in [0, 1], got {gain}')
    control = base_control_from_msg(msg, scenario, mode)
    return dict(base_control=control,
                ee_pose_des=goal, ee_displacement=displacement, base_pose_ini=base,
                total_time=times['total_time'], accel_time=times['accel_time'],
                decel_time=times['decel_time'], dt=times['control_period'],
                mode=TrackingMode(mode), base_attitude_final=base_final, tracked=tracked,
                momentum=momentum, ee_trajectory=traj, redundancy=scheme, redundancy_gain=gain)


# --- issue #22: base attitude control by wheels -------------------------------------------------
def base_control_from_msg(msg: TaskDefinition, scenario: Scenario, mode: int) -> BaseControl:
    """TaskDefinition.base_control and its controller fields over the scenario's (validated)."""
    dft = base_control_of(scenario.task_defaults)
    try:
        ctrl = BaseControl(
            mode=msg.base_control or dft.mode,
            kp=float(msg.attitude_kp) or dft.kp, kd=float(msg.attitude_kd) or dft.kd,
            torque_saturation=(np.asarray(msg.wheel_torque_saturation, float)
                               if len(msg.wheel_torque_saturation) else dft.torque_saturation),
            momentum_saturation=(np.asarray(msg.wheel_momentum_saturation, float)
                                 if len(msg.wheel_momentum_saturation)
                                 else dft.momentum_saturation)).validated()
    except (TypeError, ValueError) as exc:
        raise RequestError(str(exc)) from exc
    if ctrl.active and mode != TrackingMode.POSE:
        raise RequestError(f'task.base_control: {ctrl.mode!r} needs tracking mode 1 (pose '
                           f'tracking); modes 2 and 3 prescribe the base attitude')
    return ctrl


def finish_goal(fields: dict[str, Any], scenario: Scenario, start: pin.SE3) -> dict[str, Any]:
    """Resolve the goal of :func:`task_fields_from_msg` fields against the start pose.

    Pops ``ee_displacement``: with one, x_e_des = the displacement applied to ``start``
    (:func:`~ffsm_analysis.model.poses.displaced`).  The goal of a straight-line task must be
    within
    the arm's reach (the error gives the start pose).  Returns ``fields`` (TrackingTask keywords).
    """
    disp = fields.pop('ee_displacement', None)
    if disp is not None:
        fields['ee_pose_des'] = displaced(start, disp)
    if fields['ee_trajectory'] is None:
        _check_reach(scenario, fields['ee_pose_des'], fields['base_pose_ini'],
                     'task.ee_displacement' if disp is not None else 'task.ee_pose_des', start)
    return fields


def task_from_msg(msg: TaskDefinition, scenario: Scenario,
                  bounds: RequestBounds | None = None,
                  limits: ConstraintLimits | None = None) -> TrackingTask:
    """TrackingTask from a TaskDefinition, defaults filled in from the scenario.

    An explicit or named q_ini must lie inside the joint-angle limits in force (``limits``,
    default the scenario's): a task that starts outside them is a bad request, not an
    incompetent configuration.
    """
    fields = task_fields_from_msg(msg, scenario, bounds)
    q_ini = resolve_q_ini(msg, scenario, fields['base_pose_ini'], fields['ee_trajectory'])
    lim = limits or scenario.limits
    if len(msg.q_ini) or msg.named_configuration:
        name = 'task.q_ini' if len(msg.q_ini) else 'task.named_configuration'
        check_joint_values(q_ini, lim.q_min, lim.q_max, name, scenario.system.joint_names)
    sysm = scenario.system
    start = sysm.ee_pose(sysm.configuration(q_ini, fields['base_pose_ini']))
    return scenario.task(q_ini=q_ini, **finish_goal(fields, scenario, start))


def optimization_overrides(msg: TaskDefinition, scenario: Scenario,
                           bounds: RequestBounds | None = None) -> dict[str, Any]:
    """``task_overrides`` of the initial-configuration optimization: task fields + x_e_ini."""
    fields = task_fields_from_msg(msg, scenario, bounds)
    if len(msg.q_ini) or msg.named_configuration:
        raise RequestError('task.q_ini: the optimization searches q_ini itself; leave '
                           'task.q_ini and task.named_configuration empty')
    ee_ini = _optional(msg.ee_pose_ini, 'task.ee_pose_ini')
    traj = fields['ee_trajectory']
    target = (pose_to_se3(ee_ini, 'task.ee_pose_ini') if ee_ini
              else traj.pose(0) if traj is not None else scenario.ee_pose_ini)
    _check_reach(scenario, target, fields['base_pose_ini'], 'task.ee_pose_ini')
    if traj is not None:
        try:
            traj.check_start(target, 'task.ee_pose_ini')
        except TaskError as exc:
            raise RequestError(str(exc)) from exc
    fields = finish_goal(fields, scenario, target)
    fields['ee_pose_ini'] = target
    return fields


def job_overrides(request: Any, scenario: Scenario,
                  bounds: RequestBounds | None = None) -> dict[str, Any]:
    """Worker ``task_overrides`` of optimizations and sweeps: task, x_e_ini, payload, limits."""
    out = optimization_overrides(request.task, scenario, bounds)
    out['payload'] = payload_from_msgs(request.payload, scenario, bounds)
    out['limits'] = require_bounded(limits_from_msgs(request.limits, scenario),
                                    scenario.system.joint_names)
    out['search'] = search_from_msgs(request.search, scenario, bounds)
    try:
        out['payload'].check_up_to(out['search'].lambda_upper)
    except ValueError as exc:
        raise RequestError(str(exc)) from exc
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


def pso_from_msgs(seq: Any, scenario: Scenario,
                  bounds: RequestBounds | None = None) -> tuple[dict[str, Any], Any, int]:
    """PSO settings mapping, search bounds (or None) and workers from PsoSettings.

    Sizes are checked against ``bounds`` (the node's operator-set bounds); a request may not
    name a Dask scheduler.
    """
    b = bounds or UNBOUNDED
    spec = _optional(seq, 'pso')
    if spec is None:
        for name in ('particles', 'generations'):
            b.count(int(scenario.pso.get(name, 100)), f'pso.{name} (node default)',
                    f'max_{name}')
        return {}, None, 0
    if spec.scheduler_address:
        raise RequestError('pso.scheduler_address: a request may not name a Dask scheduler; '
                           'the operator sets the node parameter dask_scheduler_address')
    settings: dict[str, Any] = {'minimize': bool(spec.minimize)}
    for name in ('particles', 'generations', 'seed'):
        if getattr(spec, name):
            settings[name] = int(getattr(spec, name))
    for name in ('particles', 'generations'):
        value = settings.get(name, int(scenario.pso.get(name, 100)))
        b.count(value, f'pso.{name}' + ('' if name in settings else ' (node default)'),
                f'max_{name}')
    b.count(int(spec.workers), 'pso.workers', 'max_workers')
    for name in ('c1', 'c2', 'inertia_weight', 'velocity_clamp'):
        v = float(getattr(spec, name))
        if not math.isfinite(v):
            raise RequestError(f'pso.{name}: must be finite')
        if v:
            settings[name] = v
    if len(spec.q_r_min) or len(spec.q_r_max):
        n = scenario.system.n
        lo = _finite_list(spec.q_r_min, 'pso.q_r_min', n)
        hi = _finite_list(spec.q_r_max, 'pso.q_r_max', n)
        if np.any(lo >= hi):
            raise RequestError('pso.q_r_min: must be < pso.q_r_max for every joint')
        sysm = scenario.system
        check_joint_values(lo, sysm.q_min, sysm.q_max, 'pso.q_r_min', sysm.joint_names)
        check_joint_values(hi, sysm.q_min, sysm.q_max, 'pso.q_r_max', sysm.joint_names)
        q_bounds = (lo, hi)
    else:
        q_bounds = None
    return settings, q_bounds, int(spec.workers)


def payload_from_msgs(seq: Any, scenario: Scenario,
                      bounds: RequestBounds | None = None) -> Payload:
    """Payload from an optional PayloadSpec (empty => scenario payload; zero fields => default).

    Beyond the rigid-body checks of :class:`Payload`, magnitudes must be plausible: mass at
    most ``MAX_PAYLOAD_MASS``, CoM within a few arm lengths of the last link, principal moments
    at most ``m (2 L)^2`` with ``L`` that distance bound (a body larger than that would not fit
    in the workspace).
    """
    spec = _optional(seq, 'payload')
    dft = scenario.payload
    if spec is None:
        return dft
    sysm = scenario.system
    frame = str(spec.frame) or dft.frame or sysm.last_link_frame
    if len(frame) > MAX_NAME_LENGTH:
        raise RequestError(f'payload.frame: a frame name of at most {MAX_NAME_LENGTH} '
                           f'characters, got {len(frame)}')
    try:
        placement = sysm.frame_in_last_link(frame, 'payload.frame')
    except PayloadError as exc:
        raise RequestError(str(exc)) from exc
    for k, c in zip('xyz', (spec.coeff_x, spec.coeff_y, spec.coeff_z), strict=True):
        if len(c) > (bounds or UNBOUNDED).max_polynomial_degree + 1:
            raise RequestError(f'payload.coeff_{k}: {len(c)} coefficients exceed the bound '
                               f'{(bounds or UNBOUNDED).max_polynomial_degree + 1} (node '
                               'parameter max_polynomial_degree)')
    pi = [spec.principal_inertia.x, spec.principal_inertia.y, spec.principal_inertia.z]
    com = [spec.com.x, spec.com.y, spec.com.z]
    q = spec.orientation
    rot = (np.eye(3) if (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0)
           else quaternion_to_matrix(q, 'payload.orientation'))
    coeffs = []
    for k, c in zip('xyz', (spec.coeff_x, spec.coeff_y, spec.coeff_z), strict=True):
        coeffs.append(_finite_list(c, f'payload.coeff_{k}') if len(c) else
                      dft.coefficients['xyz'.index(k)])
    mass = float(spec.nominal_mass)
    if mass < 0.0 or not math.isfinite(mass):
        raise RequestError(f'payload.nominal_mass: must be finite and > 0 kg, got {mass}')
    if mass > MAX_PAYLOAD_MASS:
        raise RequestError(f'payload.nominal_mass: {mass:.6g} kg exceeds the plausible bound '
                           f'{MAX_PAYLOAD_MASS:.0e} kg')
    try:
        # com and orientation are in ``frame``; the default CoM is the same point seen from it
        out = Payload(mass=mass if mass > 0.0 else dft.mass,
                      principal_inertia=(pi if any(pi) else dft.principal_inertia),
                      com=com if any(com) else placement.actInv(dft.com), rotation=rot,
                      coefficients=tuple(coeffs)).expressed_in(placement, frame)
    except ValueError as exc:
        raise RequestError(str(exc)) from exc
    size = payload_size_bound(scenario)
    dist = float(np.linalg.norm(out.com))
    if dist > size:
        raise RequestError(f'payload.com: {dist:.6g} m from the last link exceeds the bound '
                           f'{size:.3g} m (twice the arm reach, at least 10 m)')
    i_max = out.mass * (2.0 * size) ** 2
    if np.any(out.principal_inertia > i_max):
        raise RequestError(f'payload.principal_inertia: {out.principal_inertia.tolist()} kg m^2 '
                           f'exceeds m (2 L)^2 = {i_max:.3g} kg m^2 for L = {size:.3g} m')
    return out


def arm_reach(scenario: Scenario) -> float:
    """Upper bound of the distance from joint 1 to the end effector (sum of link offsets)."""
    model = scenario.system.model
    reach = sum(float(np.linalg.norm(model.jointPlacements[j].translation))
                for j in range(3, model.njoints))
    return reach + float(np.linalg.norm(model.frames[scenario.system.ee_id].placement
                                        .translation))


def payload_size_bound(scenario: Scenario) -> float:
    """Largest plausible payload dimension / CoM offset (m): 2 x reach, at least 10 m."""
    return max(10.0, 2.0 * arm_reach(scenario))


def search_from_msgs(seq: Any, scenario: Scenario,
                     bounds: RequestBounds | None = None) -> SearchSettings:
    """Search settings (zero fields => scenario default), bounded in effort by ``bounds``."""
    spec = _optional(seq, 'search')
    dft = scenario.search
    if spec is None:
        (bounds or UNBOUNDED).search(dft.initial_step, dft.max_refinements, dft.lambda_upper)
        return dft
    for name in ('initial_step', 'lambda_upper'):
        if not math.isfinite(getattr(spec, name)):
            raise RequestError(f'search.{name}: must be finite')
    try:
        out = SearchSettings(spec.initial_step or dft.initial_step,
                             int(spec.max_refinements or dft.max_refinements),
                             spec.lambda_upper or dft.lambda_upper).validated()
    except ValueError as exc:
        raise RequestError(str(exc)) from exc
    (bounds or UNBOUNDED).search(out.initial_step, out.max_refinements, out.lambda_upper)
    return out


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


def payload_coefficient(lam: float, payload: Payload, bounds: RequestBounds | None = None,
                        field: str = 'payload_lambda', positive: bool = False) -> float:
    """A requested payload coefficient, checked (error naming ``field``).

    Finite, >= 0 (> 0 with ``positive``), at most the node parameter ``max_lambda_upper``, and
    the payload's c(lambda) physical up to it.
    """
    lam = float(lam)
    if not (math.isfinite(lam) and (lam > 0.0 if positive else lam >= 0.0)):
        raise RequestError(f'{field}: must be finite and {">" if positive else ">="} 0, got {lam}')
    (bounds or UNBOUNDED).ceiling(lam, field, 'max_lambda_upper')
    try:
        payload.check_up_to(max(lam, 1.0))
    except ValueError as exc:
        raise RequestError(str(exc)) from exc
    return lam


def durations_from_msg(values: Any, dt: float, bounds: RequestBounds | None = None
                       ) -> list[float]:
    """``CapacityVsDuration.durations`` checked, rounded to the control period.

    1 to ``max_durations`` finite durations > 0 s, each bounded in samples (``max_task_samples``).
    """
    b = bounds or UNBOUNDED
    if not len(values):
        raise RequestError('durations: give at least one duration [s]')
    b.count(len(values), 'durations', 'max_durations')
    out = []
    for i, d in enumerate(_finite_list(values, 'durations')):
        if d <= 0.0:
            raise RequestError(f'durations[{i}]: must be > 0 s, got {d:g}')
        grid = max(1, round(d / dt)) * dt
        b.samples(grid, dt)
        out.append(grid)
    return out


class NonFiniteResult(RuntimeError):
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
                              name=index_name(cap.kind, int(cap.index), joint_names),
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


def describe_request(request: Any, scenario: Scenario) -> dict[str, Any]:
    """Keyword arguments of :func:`~.describe.describe_robot` from a request."""
    if len(request.named_configuration) > MAX_NAME_LENGTH:
        raise RequestError(f'named_configuration: at most {MAX_NAME_LENGTH} characters')
    bp = _optional(request.base_pose, 'base_pose')
    return dict(q=_finite_list(request.q, 'q', scenario.system.n) if len(request.q) else None,
                base_pose=pose_to_se3(bp, 'base_pose') if bp else None,
                configuration=str(request.named_configuration))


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
    response.end_effector_frame = s.end_effector_frame
    response.q = _fl(s.q)
    response.configuration = s.configuration
    response.base_pose = se3_to_pose(s.base_pose)
    response.ee_pose = se3_to_pose(s.ee_pose)
    response.ee_pose_vector = _fl(s.ee_pose_vector)
    response.euler_convention = s.euler_convention
    response.warnings = list(s.warnings)
    return response


def motion_from_msg(motion: MotionPlan, joint_names: list[str], max_points: int
                    ) -> dict[str, np.ndarray]:
    """A received ``MotionPlan`` as arrays, every field checked (issue #25, N2).

    Joint names must be the model's, every point must carry ``n`` finite positions and
    velocities (accelerations and efforts: ``n`` or none), times must increase, the base
    trajectory must have one finite transform (unit quaternion) and twist per joint point, and
    there may be at most ``max_points`` points.  Raises :class:`RequestError` naming the field.
    """
    jt, bt = motion.joint_trajectory, motion.base_trajectory
    n = len(joint_names)
    if list(jt.joint_names) != list(joint_names):
        raise RequestError(f'motion.joint_trajectory.joint_names: expected the model joints '
                           f'{joint_names}, got {list(jt.joint_names)[:12]}')
    k = len(jt.points)
    if not 1 <= k <= max_points:
        raise RequestError(f'motion.joint_trajectory.points: expected 1 to {max_points}, got {k}')
    if len(bt.points) != k:
        raise RequestError(f'motion.base_trajectory.points: expected {k} (one per joint point), '
                           f'got {len(bt.points)}')
    q, qd = np.zeros((k, n)), np.zeros((k, n))
    times = np.zeros(k)
    base, twist = np.zeros((k, 7)), np.zeros((k, 6))
    for i, (p, b) in enumerate(zip(jt.points, bt.points, strict=True)):
        where = f'motion point {i}'
        q[i] = _finite_list(p.positions, f'{where}: positions', n)
        qd[i] = _finite_list(p.velocities, f'{where}: velocities', n)
        for name in ('accelerations', 'effort'):
            if len(getattr(p, name)):
                _finite_list(getattr(p, name), f'{where}: {name}', n)
        times[i] = duration_to_sec(p.time_from_start)
        if len(b.transforms) != 1 or len(b.velocities) != 1:
            raise RequestError(f'{where}: the base needs 1 transform and 1 velocity')
        tf, tw = b.transforms[0], b.velocities[0]
        r = tf.rotation
        base[i] = _finite_list([tf.translation.x, tf.translation.y, tf.translation.z, r.x, r.y,
                                r.z, r.w], f'{where}: base transform', 7)
        if abs(float(np.linalg.norm(base[i, 3:])) - 1.0) > 1e-6:
            raise RequestError(f'{where}: base rotation is not a unit quaternion')
        twist[i] = _finite_list([tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x,
                                 tw.angular.y, tw.angular.z], f'{where}: base twist', 6)
    if k > 1 and np.any(np.diff(times) <= 0.0):
        raise RequestError('motion.joint_trajectory: time_from_start must increase')
    # Issue #22: the wheels' stored momentum, s x 3 (empty: a free-floating base).
    h_w = (_finite_list(motion.wheel_momentum, 'motion.wheel_momentum', 3 * k).reshape(k, 3)
           if len(motion.wheel_momentum) else None)
    return {'times': times, 'q': q, 'qdot': qd, 'base': base, 'base_twist': twist,
            'wheel_momentum': h_w}


# --- capacity atlas (issue #24) --------------------------------------------------------------
def atlas_grid_from_goal(goal: Any, max_offset: float) -> Any:
    """GoalGrid of a ComputeAtlas goal; offsets and radii within ``max_offset`` m (2x reach)."""
    from ffsm_analysis.study.atlas import AtlasError, GoalGrid

    kind = str(goal.grid_kind) or 'box'
    if kind == 'box':
        vals = {}
        for name in ('box_lower', 'box_upper', 'box_points'):
            v = list(getattr(goal, name))
            if len(v) != 3:
                raise RequestError(f'{name}: expected 3 values (x, y, z), got {len(v)}')
            vals[name] = v
        for name in ('box_lower', 'box_upper'):
            if not all(math.isfinite(x) and abs(x) <= max_offset for x in vals[name]):
                raise RequestError(f'{name}: offsets must be finite and within {max_offset:.3g} '
                                   "m (2 x the arm's reach)")
        grid = GoalGrid('box', tuple(vals['box_lower']), tuple(vals['box_upper']),
                        tuple(int(p) for p in vals['box_points']))
    elif kind == 'shell':
        radii = list(goal.shell_radii)
        if not all(math.isfinite(r) and 0.0 <= r <= max_offset for r in radii):
            raise RequestError(f'shell_radii: must be finite, in [0, {max_offset:.3g}] m (2 x '
                               "the arm's reach)")
        grid = GoalGrid('shell', radii=tuple(radii), directions=int(goal.shell_directions))
    else:
        raise RequestError(f"grid_kind: 'box' or 'shell', got {kind!r}")
    try:
        return grid.validated()
    except AtlasError as exc:
        raise RequestError(str(exc).replace('grid.lower', 'box_lower').replace(
            'grid.points', 'box_points').replace('grid.radii', 'shell_radii').replace(
            'grid.directions', 'shell_directions')) from exc


def atlas_orientations(values: Any, max_count: int) -> tuple:
    """Goal rotations (phi_1, phi_2, phi_3) [rad] from the flattened ``orientations`` field."""
    v = [float(x) for x in values]
    if len(v) % 3:
        raise RequestError(f'orientations: 3 numbers per rotation, got {len(v)} numbers')
    if len(v) // 3 > max_count:
        raise RequestError(f'orientations: {len(v) // 3} rotations exceed the bound {max_count} '
                           '(node parameter max_atlas_cells)')
    if not all(math.isfinite(x) and abs(x) <= 2.0 * math.pi for x in v):
        raise RequestError('orientations: angles must be finite, within [-2 pi, 2 pi] rad')
    return tuple(tuple(v[i:i + 3]) for i in range(0, len(v), 3)) or ((0.0, 0.0, 0.0),)
