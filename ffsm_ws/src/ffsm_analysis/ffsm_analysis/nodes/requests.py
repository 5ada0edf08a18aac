"""Node request layer: ``ffsm_msgs`` requests -> the core's inputs, every field checked.

A request becomes a :class:`~ffsm_analysis.scenario.problem.Problem` here (:func:`job_problem`,
:func:`optimization_problem`) or, for single runs, a TrackingTask (:func:`task_from_msg`):
fields left empty or zero take the scenario's configured default (see the .msg files), and
every validation error is a :class:`~ffsm_analysis.nodes.conversions.RequestError` naming the
field.  Requests are untrusted: sizes and effort are bounded by the operator's
:class:`~ffsm_analysis.nodes.bounds.RequestBounds`.  No rclpy here.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from trajectory_msgs.msg import MultiDOFJointTrajectory

from ffsm_analysis.capacity.mlcc import SearchSettings
from ffsm_analysis.capacity.time_optimal import DEFAULT_SAFETY, TimeOptimalSettings
from ffsm_analysis.model import reach as model_reach
from ffsm_analysis.model.geometry import GeometryError, Shape
from ffsm_analysis.model.payload import Payload, PayloadError, check_coefficient
from ffsm_analysis.model.poses import displaced, pose_text
from ffsm_analysis.model.reach import check_reach
from ffsm_analysis.motion.attitude_control import BaseControl
from ffsm_analysis.motion.constraints import ConstraintLimits
from ffsm_analysis.motion.ik import IkSettings, solve_initial_configuration
from ffsm_analysis.motion.redundancy import registered_schemes
from ffsm_analysis.motion.tracking import TrackingMode, TrackingTask
from ffsm_analysis.motion.tracking_modes import MODES, as_mode
from ffsm_analysis.motion.trajectory import EeTrajectory, TaskError
from ffsm_analysis.nodes.bounds import RequestBounds
from ffsm_analysis.nodes.constraint_msgs import limits_from_msgs
from ffsm_analysis.nodes.conversions import (
    UNBOUNDED,
    IkFailed,
    RequestError,
    _finite_list,
    _optional,
    check_joint_values,
    duration_to_sec,
    pose_to_se3,
    quaternion_to_matrix,
    require_bounded,
)
from ffsm_analysis.scenario.config import Scenario, base_control_of
from ffsm_analysis.scenario.problem import Problem, TaskSpec
from ffsm_msgs.msg import MotionPlan, TaskDefinition

if TYPE_CHECKING:
    from ffsm_analysis.study.atlas import AtlasSpec

MAX_PAYLOAD_MASS = 1.0e8          # kg; 240x the ISS: beyond that the input is a unit error
MAX_NAME_LENGTH = 256             # characters of a frame name in a request
# Plausibility of a request's rates (issue #31): beyond them the input is a unit or encoding
# error (a knot velocity of 1e300 overflowed the interpolation into an internal error).
MAX_KNOT_SPEED = 100.0            # m/s, end-effector knot velocity
MAX_KNOT_RATE = 100.0             # rad/s, end-effector knot angular velocity
MAX_BASE_SPEED = 100.0            # m/s, |P| / total mass of an initial momentum
MAX_BASE_RATE = 10.0              # rad/s, |L| / (total mass x (10 m + reach)^2)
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
            v = _finite_list([tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x,
                              tw.angular.y, tw.angular.z], f'{where} velocity')
            if np.linalg.norm(v[:3]) > MAX_KNOT_SPEED or np.linalg.norm(v[3:]) > MAX_KNOT_RATE:
                raise RequestError(f'{where} velocity: |v| {np.linalg.norm(v[:3]):.3g} m/s, '
                                   f'|w| {np.linalg.norm(v[3:]):.3g} rad/s exceed the plausible '
                                   f'{MAX_KNOT_SPEED:g} m/s, {MAX_KNOT_RATE:g} rad/s')
            vels.append(v)
    try:
        return EeTrajectory.from_poses(times, poses, np.array(vels) if with_vel else None)
    except TaskError as exc:
        raise RequestError(str(exc)) from exc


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
    name = scenario.default_configuration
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
    far = check_reach(scenario.system, target.translation, base, field)
    if far is not None:
        hint = (f'the start pose is {pose_text(start)}' if start is not None
                else default_start(scenario, base))
        raise RequestError(f'{far.message} ({hint})')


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
        return scenario.configuration(scenario.default_configuration)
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
            else scenario.configuration(scenario.default_configuration))
    ik = scenario.ik
    res = solve_initial_configuration(scenario.system, target, seed, base=base,
                                      tolerance=ik.tolerance, max_iterations=ik.max_iterations)
    if not res.success:
        raise IkFailed(f'task.ee_pose_ini: inverse kinematics failed from task.q_seed: '
                       f'{res.message} (residual {res.residual_position:.3g} m) for the target '
                       f'{pose_text(target)}; {default_start(scenario, base)}')
    return res.q


def _path_from_msg(msg: TaskDefinition, scenario: Scenario, base: pin.SE3,
                   bounds: RequestBounds | None) -> tuple[Any, Any, EeTrajectory | None]:
    """Goal x_e_des, displacement and waypoint trajectory of a request (one way to the goal)."""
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
    return goal, displacement, traj


def _times_from_msg(msg: TaskDefinition, scenario: Scenario, traj: EeTrajectory | None,
                    bounds: RequestBounds | None) -> dict[str, float]:
    """Timing fields (0: the scenario's), the task bounded in samples."""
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
    return times


def _mode_fields(msg: TaskDefinition, scenario: Scenario, base: pin.SE3) -> dict[str, Any]:
    """Tracking mode, its base attitude profile, tracked quantity, momentum and redundancy."""
    d = scenario.task_defaults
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
    if momentum is not None:
        _check_momentum(momentum, scenario)
    scheme = msg.redundancy_resolution or str(d.get('redundancy_resolution', 'min_norm'))
    if scheme not in registered_schemes():
        raise RequestError(f'task.redundancy_resolution: unknown scheme {scheme!r}; one of '
                           f'{list(registered_schemes())}')
    gain = float(msg.redundancy_gain) or float(d.get('redundancy_gain', 1.0))
    if not (math.isfinite(gain) and 0.0 <= gain <= 1.0):
        raise RequestError(f'task.redundancy_gain: must be in [0, 1], got {gain}')
    return dict(mode=as_mode(mode), base_attitude_final=base_final, tracked=tracked,
                momentum=momentum, redundancy=scheme, redundancy_gain=gain)


def _check_momentum(momentum: np.ndarray, scenario: Scenario) -> None:
    """A plausible initial momentum [P; L_G] (issue #31).

    The base drifting at most ``MAX_BASE_SPEED`` and turning at most ``MAX_BASE_RATE`` if the
    whole system carried it.
    """
    model = scenario.system.model
    mass = float(sum(model.inertias[j].mass for j in range(1, model.njoints)))
    size = 10.0 + arm_reach(scenario)
    v, w = np.linalg.norm(momentum[:3]) / mass, np.linalg.norm(momentum[3:]) / (mass * size**2)
    if v > MAX_BASE_SPEED or w > MAX_BASE_RATE:
        raise RequestError(f'task.initial_momentum: |P| / m = {v:.3g} m/s, |L| / (m L^2) = '
                           f'{w:.3g} rad/s (L = {size:.3g} m) exceed the plausible '
                           f'{MAX_BASE_SPEED:g} m/s, {MAX_BASE_RATE:g} rad/s')


def task_fields_from_msg(msg: TaskDefinition, scenario: Scenario,
                         bounds: RequestBounds | None = None) -> dict[str, Any]:
    """TrackingTask keyword fields other than q_ini, defaults filled in from the scenario.

    Also ``ee_displacement`` (resolved against the start pose by :func:`finish_goal`).
    """
    names = list(msg.joint_names)
    if names and names != scenario.system.joint_names:
        raise RequestError(f'task.joint_names: must be empty or {scenario.system.joint_names}, '
                           f'got {names}')
    bp = _optional(msg.base_pose_ini, 'task.base_pose_ini')
    base = pose_to_se3(bp, 'task.base_pose_ini') if bp else scenario.base_pose_ini
    goal, displacement, traj = _path_from_msg(msg, scenario, base, bounds)
    times = _times_from_msg(msg, scenario, traj, bounds)
    fields = _mode_fields(msg, scenario, base)
    control = base_control_from_msg(msg, scenario, int(fields['mode']))
    return dict(base_control=control,
                ee_pose_des=goal, ee_displacement=displacement, base_pose_ini=base,
                total_time=times['total_time'], accel_time=times['accel_time'],
                decel_time=times['decel_time'], dt=times['control_period'],
                ee_trajectory=traj, **fields)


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


def _ik_target(msg: TaskDefinition, scenario: Scenario, fields: dict[str, Any]) -> pin.SE3:
    """x_e_ini of a search over q_ini: ee_pose_ini, else the first waypoint or the scenario's."""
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
    return target


def service_task(request: Any, scenario: Scenario, bounds: RequestBounds | None = None
                 ) -> tuple[TrackingTask, Payload, ConstraintLimits]:
    """Task, payload and limits of a single-run request (the scenario's for empty fields)."""
    limits = require_bounded(limits_from_msgs(request.limits, scenario),
                             scenario.system.joint_names)
    task = task_from_msg(request.task, scenario, bounds, limits)
    return task, payload_from_msgs(request.payload, scenario, bounds), limits


def feasibility_lambda(request: Any, payload: Payload,
                       bounds: RequestBounds | None = None) -> float:
    """The lambda of a CheckPayloadFeasibility request (checked by :func:`payload_coefficient`).

    ``payload_mass`` / the nominal mass when given, else ``payload_lambda``.
    """
    mass = float(request.payload_mass)
    if not math.isfinite(mass) or mass < 0.0:
        raise RequestError('payload_mass: must be finite and >= 0 kg')
    if mass == 0.0:
        return payload_coefficient(request.payload_lambda, payload, bounds)
    if payload.mass <= 0.0:
        raise RequestError('payload_mass: the nominal payload mass is zero')
    return payload_coefficient(mass / payload.mass, payload, bounds,
                               f'payload_mass: {mass:g} kg / nominal {payload.mass:g} kg '
                               '= lambda')


def optimization_problem(msg: TaskDefinition, source: Any, scenario: Scenario,
                         bounds: RequestBounds | None = None) -> Problem:
    """The task and IK target x_e_ini of a search over q_ini (Eq. 22) as a Problem.

    ``source``: the node's system source (what workers rebuild); ``scenario``: its defaults.
    Payload, limits and search stay the scenario's (:func:`job_problem` sets them).
    """
    fields = task_fields_from_msg(msg, scenario, bounds)
    target = _ik_target(msg, scenario, fields)
    spec = TaskSpec.from_mapping(finish_goal(fields, scenario, target))
    return Problem(source, spec, target)


def job_problem(request: Any, source: Any, scenario: Scenario,
                bounds: RequestBounds | None = None) -> Problem:
    """The Problem of an optimization, sweep or atlas request, every field checked.

    Task, x_e_ini, payload, limits and search settings; the payload physical up to
    ``search.lambda_upper``.
    """
    problem = optimization_problem(request.task, source, scenario, bounds)
    payload = payload_from_msgs(request.payload, scenario, bounds)
    limits = require_bounded(limits_from_msgs(request.limits, scenario),
                             scenario.system.joint_names)
    search = search_from_msgs(request.search, scenario, bounds)
    try:
        payload.check_up_to(search.lambda_upper)
    except ValueError as exc:
        raise RequestError(str(exc)) from exc
    return dataclasses.replace(problem, payload=payload, limits=limits, search=search)


def ik_request(request: Any, scenario: Scenario, bounds: RequestBounds | None = None
               ) -> tuple[pin.SE3, np.ndarray, pin.SE3, IkSettings]:
    """A SolveInitialConfiguration request: target, seed, base pose and IK settings.

    Empty fields: the scenario's x_e_ini, default configuration, x_b_ini and ``ik`` section.
    """
    b = bounds or UNBOUNDED
    sysm = scenario.system
    bp = _optional(request.base_pose, 'base_pose')
    base = pose_to_se3(bp, 'base_pose') if bp else scenario.base_pose_ini
    ep = _optional(request.ee_pose, 'ee_pose')
    target = pose_to_se3(ep, 'ee_pose') if ep else scenario.ee_pose_ini
    seed = (check_joint_values(_finite_list(request.q_seed, 'q_seed', sysm.n), sysm.q_min,
                               sysm.q_max, 'q_seed', sysm.joint_names)
            if len(request.q_seed)
            else scenario.configuration(scenario.default_configuration))
    tol = float(request.tolerance) or scenario.ik.tolerance
    if not (np.isfinite(tol) and tol > 0):
        raise RequestError('tolerance: must be > 0')
    b.floor(tol, 'tolerance', 'min_ik_tolerance')
    iters = int(request.max_iterations or scenario.ik.max_iterations)
    b.count(iters, 'max_iterations', 'max_ik_iterations')
    return target, seed, base, IkSettings(tol, iters)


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
    sysm, size = scenario.system, payload_size_bound(scenario)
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
                      coefficients=tuple(coeffs), shape=payload_shape(spec, dft, size)
                      ).expressed_in(placement, frame)
    except ValueError as exc:
        raise RequestError(str(exc)) from exc
    dist = float(np.linalg.norm(out.com))
    if dist > size:
        raise RequestError(f'payload.com: {dist:.6g} m from the last link exceeds the bound '
                           f'{size:.3g} m (twice the arm reach, at least 10 m)')
    i_max = out.mass * (2.0 * size) ** 2
    if np.any(out.principal_inertia > i_max):
        raise RequestError(f'payload.principal_inertia: {out.principal_inertia.tolist()} kg m^2 '
                           f'exceeds m (2 L)^2 = {i_max:.3g} kg m^2 for L = {size:.3g} m')
    return out


PAYLOAD_SHAPES = ('box', 'cylinder', 'capsule', 'sphere')


def payload_shape(spec: Any, default: Payload, size_bound: float) -> Shape | None:
    """``PayloadSpec.shape_*`` -> the payload's collision shape (issue #30).

    Empty ``shape_type``: the scenario payload's shape; ``none``: no payload geometry; else a
    primitive with ``shape_size`` (positive, each at most ``size_bound`` m) at ``shape_pose``
    in the payload frame.
    """
    kind = str(spec.shape_type)
    if not kind:
        return default.shape
    if kind == 'none':
        return None
    if kind not in PAYLOAD_SHAPES:
        raise RequestError(f"payload.shape_type: one of {['', 'none', *PAYLOAD_SHAPES]}, got "
                           f'{kind[:MAX_NAME_LENGTH]!r}')
    size = _finite_list(spec.shape_size, 'payload.shape_size')
    if any(v > size_bound for v in size):
        raise RequestError(f'payload.shape_size: {size} exceeds the bound {size_bound:.3g} m')
    p, q = spec.shape_pose.position, spec.shape_pose.orientation
    rot = (np.eye(3) if (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0)
           else quaternion_to_matrix(q, 'payload.shape_pose.orientation'))
    xyz = _finite_list([p.x, p.y, p.z], 'payload.shape_pose.position')
    try:
        return Shape.parse({kind: size if len(size) != 1 else size[0], 'xyz': xyz,
                            'rpy': pin.rpy.matrixToRpy(rot).tolist()}, 'payload.shape')
    except GeometryError as exc:
        raise RequestError(str(exc).replace('payload.shape.' + kind, 'payload.shape_size')
                           ) from exc


def arm_reach(scenario: Scenario) -> float:
    """Upper bound of the distance from joint 1 to the end effector (``model.reach``)."""
    return model_reach.arm_reach(scenario.system)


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


def payload_coefficient(lam: float, payload: Payload, bounds: RequestBounds | None = None,
                        field: str = 'payload_lambda', positive: bool = False) -> float:
    """A requested payload coefficient, checked (error naming ``field``).

    Finite, >= 0 (> 0 with ``positive``), at most the node parameter ``max_lambda_upper``, and
    the payload's c(lambda) physical up to it.
    """
    try:
        lam = check_coefficient(lam, field, positive)
    except PayloadError as exc:
        raise RequestError(str(exc)) from exc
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


def describe_request(request: Any, scenario: Scenario) -> dict[str, Any]:
    """Keyword arguments of :func:`~.describe.describe_robot` from a request."""
    if len(request.named_configuration) > MAX_NAME_LENGTH:
        raise RequestError(f'named_configuration: at most {MAX_NAME_LENGTH} characters')
    bp = _optional(request.base_pose, 'base_pose')
    return dict(q=_finite_list(request.q, 'q', scenario.system.n) if len(request.q) else None,
                base_pose=pose_to_se3(bp, 'base_pose') if bp else None,
                configuration=str(request.named_configuration))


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


def atlas_spec(goal: Any, source: Any, scenario: Scenario,
               bounds: RequestBounds | None = None) -> AtlasSpec:
    """The AtlasSpec of a ComputeAtlas goal (each cell sets its goal on a straight line).

    The goal fields of the task must be empty; the cell count is bounded by
    ``max_atlas_cells`` and the configurations by ``max_configurations``.
    """
    from ffsm_analysis.study.atlas import AtlasSpec

    b = bounds or UNBOUNDED
    for name in ('ee_pose_des', 'ee_displacement'):
        if len(getattr(goal.task, name)):
            raise RequestError(f"task.{name}: the atlas sets each cell's goal; leave it empty")
    if len(goal.task.ee_trajectory.points):
        raise RequestError("task.ee_trajectory: the atlas sets each cell's goal (straight "
                           'lines); leave it empty')
    problem = job_problem(goal, source, scenario, bounds).with_task(ee_pose_des=None,
                                                                     ee_trajectory=None)
    grid = atlas_grid_from_goal(goal, 2.0 * arm_reach(scenario))
    ori = atlas_orientations(goal.orientations, b.max_atlas_cells)
    names = [str(n) for n in goal.configurations]
    b.count(len(names) + int(goal.ik_seeds), 'configurations + ik_seeds', 'max_configurations')
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise RequestError(f'configurations: {twice[:MAX_NAME_LENGTH]!r} is named twice (each '
                           'configuration once)')
    unknown = [n for n in names if n not in scenario.named_configurations]
    if unknown:
        raise RequestError(f'configurations: unknown {unknown[0]!r}; known: '
                           f'{sorted(scenario.named_configurations)}')
    n = (len(names) + int(goal.ik_seeds)) * len(ori) * grid.size
    if n == 0:
        raise RequestError('configurations: give named configurations or ik_seeds > 0')
    b.count(n, 'cells (goals x orientations x configurations)', 'max_atlas_cells')
    return AtlasSpec(problem, grid, ori, tuple(names), int(goal.ik_seeds), int(goal.seed),
                     bool(goal.breakdown))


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
