"""Analysis node: MLCC, payload feasibility, IK and initial-configuration optimization.

Services (``ffsm_msgs``): ``/ffsm/evaluate_mlcc``, ``/ffsm/check_payload_feasibility``,
``/ffsm/solve_initial_configuration``, ``/ffsm/describe_robot`` (joints, limits and their
sources, frames, masses, the end-effector pose of a configuration), ``/ffsm/capacity_vs_duration``,
``/ffsm/time_optimal_timing`` (TOPP-RA timing of a path at one payload),
``/ffsm/optimize_initial_configuration`` (blocking), the actions
``/ffsm/optimize_initial_configuration`` (per-generation feedback, cancel),
``/ffsm/analyze_capacity`` and ``/ffsm/optimize_trajectory`` (the maximum-payload path between
two poses).  Every
MLCC result, including the optimized configuration's, is published on ``/ffsm/mlcc_result``
(reliable, transient local: late subscribers get the last one); the planner republishes its
motion.

Model: parameters ``scenario``, ``robot_description``, ``end_effector_frame`` and the mount
(``spacecraft_mass``, ``spacecraft_com``, ``spacecraft_inertia``, ``mount_xyz``, ``mount_rpy``:
:mod:`ffsm_analysis.model.mounting`); the model's warnings (``Scenario.warnings``) are logged and
copied into every result's ``warnings``.  A configuration that cannot be used ends the node
with one line (:class:`~ffsm_analysis.nodes.ConfigurationError`).

Trust model: requests are untrusted (any machine on the ROS graph may call); node parameters are
operator configuration.  Every request field is validated and bounded by :class:`RequestBounds`
(node parameters ``max_*`` / ``min_*``); a request cannot name a Dask scheduler
(``dask_scheduler_address`` is a parameter) or write outside ``output_root``.

Threading: the heavy services share one mutually exclusive callback group (calls are queued and
served in turn) with their own copy of the model; IK and describe_robot run in a second group
with a second copy, so the node answers them while an MLCC is being computed
(MultiThreadedExecutor).  One optimization runs at a time (its own group, particles evaluated in
worker processes); a second goal or blocking call while one runs is rejected (BUSY), MLCC calls
are still served.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
import threading
import time
import traceback
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from ffsm_analysis.capacity.breakdown import DEFAULT_NEAR_SINGULAR, evaluate_capacity
from ffsm_analysis.capacity.duration import capacity_vs_duration, minimum_duration, time_scaled
from ffsm_analysis.capacity.mlcc import check_feasibility, evaluate_mlcc
from ffsm_analysis.capacity.time_optimal import time_optimal_timing
from ffsm_analysis.model.errors import category_of
from ffsm_analysis.model.geometry import GeometryError, Shape
from ffsm_analysis.model.mounting import SpacecraftSpec
from ffsm_analysis.motion.ik import solve_initial_configuration
from ffsm_analysis.motion.tracking import RunCanceled, TrajectoryTracker
from ffsm_analysis.nodes import (
    ConfigurationError,
    Deadline,
    error_boundary,
    error_message,
    freeze_parameters,
    in_response,
    in_result,
    spin,
)
from ffsm_analysis.nodes import constraint_msgs as cm
from ffsm_analysis.nodes import conversions as cv
from ffsm_analysis.nodes import requests as rq
from ffsm_analysis.nodes import trajectory_goal as tg
from ffsm_analysis.nodes.bounds import RequestBounds, capacity_runs, search_runs
from ffsm_analysis.nodes.jobs import job_executor
from ffsm_analysis.nodes.pricing import Pricing
from ffsm_analysis.optimization.initial_configuration import optimize_initial_configuration
from ffsm_analysis.optimization.stopping import final_cancel
from ffsm_analysis.optimization.trajectory_optimization import optimize_trajectory
from ffsm_analysis.scenario.config import ScenarioSource
from ffsm_analysis.scenario.describe import describe_robot
from ffsm_analysis.scenario.problem import Problem
from ffsm_analysis.study.atlas import AtlasSpec, check_store, run_atlas
from ffsm_analysis.study.curves import lambda_grid
from ffsm_analysis.study.outputs import default_output_root, output_target
from ffsm_analysis.study.results_io import write_json, write_sweep_outputs
from ffsm_analysis.study.sweeps import configuration_sweep
from ffsm_msgs.action import AnalyzeCapacity, ComputeAtlas, OptimizeTrajectory
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import (
    DurationCapacity,
    FeasibilityResult,
    InitialConfigurationResult,
    MlccResult,
)
from ffsm_msgs.srv import (
    CapacityVsDuration,
    CheckPayloadFeasibility,
    DescribeRobot,
    EvaluateMlcc,
    OptimizeInitialConfiguration,
    SolveInitialConfiguration,
    TimeOptimalTiming,
)

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
REJECTIONS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def declare_bounds(node: Node) -> RequestBounds:
    """Declare the operator's request bounds (one parameter per field) and read them."""
    for f in dataclasses.fields(RequestBounds):
        node.declare_parameter(f.name, f.default)
    return RequestBounds.from_mapping(
        {f.name: node.get_parameter(f.name).value for f in dataclasses.fields(RequestBounds)})


SPACECRAFT_PARAMETERS = (
    ('spacecraft_mass', 0.0, 'kg; 0 = no spacecraft (the URDF root link is the base)'),
    ('spacecraft_com', [0.0, 0.0, 0.0], 'm, spacecraft frame'),
    ('spacecraft_inertia', [0.0, 0.0, 0.0],
     'kg m^2 about the CoM, spacecraft axes: 3 principal moments or 9 values (row-major)'),
    ('mount_xyz', [0.0, 0.0, 0.0], "m: the arm URDF's root link frame in the spacecraft frame"),
    ('mount_rpy', [0.0, 0.0, 0.0], 'rad, URDF roll-pitch-yaw (R = Rz Ry Rx)'),
)


def declare_spacecraft(node: Node) -> SpacecraftSpec | None:
    """Declare the mount parameters (``spacecraft_*``, ``mount_*``) and read them.

    Read-only, any numeric type (integers are accepted); validated by
    :meth:`SpacecraftSpec.from_parameters` (``ModelError`` naming the parameter).
    """
    for name, default, text in SPACECRAFT_PARAMETERS:
        node.declare_parameter(name, default, ParameterDescriptor(
            description=text, read_only=True, dynamic_typing=True))
    values = {name: node.get_parameter(name).value for name, _, _ in SPACECRAFT_PARAMETERS}
    vec = {k: (list(v) if isinstance(v, list | tuple) or hasattr(v, 'tolist') else [v])
           for k, v in values.items() if k != 'spacecraft_mass'}
    return SpacecraftSpec.from_parameters(values['spacecraft_mass'], vec['spacecraft_com'],
                                          vec['spacecraft_inertia'], vec['mount_xyz'],
                                          vec['mount_rpy'])


BODY_PARAMETERS = (
    ('spacecraft_body_shape', '', "'' (the scenario's geometry.spacecraft), box, cylinder, "
     'capsule or sphere: the spacecraft body for collision checks (issue #30)'),
    ('spacecraft_body_size', [0.0], 'm: box x y z edges; cylinder/capsule radius length; sphere '
     'radius'),
    ('spacecraft_body_xyz', [0.0, 0.0, 0.0], 'm: the body in the base (spacecraft) frame'),
    ('spacecraft_body_rpy', [0.0, 0.0, 0.0], 'rad, roll-pitch-yaw of the body (R = Rz Ry Rx)'),
)


def declare_spacecraft_body(node: Node) -> Shape | None:
    """Declare the spacecraft body parameters (``spacecraft_body_*``, read-only) and read them.

    None when ``spacecraft_body_shape`` is empty; errors (``GeometryError``) name the parameter.
    """
    for name, default, text in BODY_PARAMETERS:
        node.declare_parameter(name, default, ParameterDescriptor(
            description=text, read_only=True, dynamic_typing=True))
    v = {name: node.get_parameter(name).value for name, _, _ in BODY_PARAMETERS}
    kind = str(v['spacecraft_body_shape'])
    if not kind:
        return None
    size = list(v['spacecraft_body_size'])
    try:
        return Shape.parse({kind: size if len(size) != 1 else size[0],
                            'xyz': list(v['spacecraft_body_xyz']),
                            'rpy': list(v['spacecraft_body_rpy'])}, 'spacecraft_body')
    except GeometryError as exc:
        raise GeometryError(str(exc).replace('spacecraft_body.' + kind, 'spacecraft_body_size')
                            .replace('spacecraft_body.xyz', 'spacecraft_body_xyz')
                            .replace('spacecraft_body.rpy', 'spacecraft_body_rpy')
                            .replace('spacecraft_body:', 'spacecraft_body_shape:')) from exc


def load_node_scenario(node: Node, source: ScenarioSource) -> Any:
    """Build the scenario of ``source``; a configuration error becomes one line."""
    try:
        return source.load()
    except (ValueError, OSError) as exc:
        raise ConfigurationError(f'{node.get_fully_qualified_name()}: {exc}') from exc


ERROR_CODES = {'invalid': MlccResult.INVALID_REQUEST, 'ik_failed': MlccResult.IK_FAILED,
               'canceled': MlccResult.CANCELED, 'internal': MlccResult.INTERNAL_ERROR}


def error_kind(exc: BaseException) -> int:
    """Error code for an exception raised while serving a request (the one mapping).

    By the exception's category (:func:`~ffsm_analysis.model.errors.category_of`: an
    ``FfsmError``'s own, other ValueError/KeyError are invalid input, the rest internal).
    """
    return ERROR_CODES[category_of(exc)]


class AnalysisNode(Node):
    """Serves the load-carrying capacity analysis of one scenario."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault('namespace', 'ffsm')
        super().__init__('analysis', **kwargs)
        self.declare_parameter('scenario', 'paper')
        self.declare_parameter('robot_description', '')
        self.declare_parameter('publish_motion_in_result', True)
        self.declare_parameter('dask_scheduler_address', '')
        self.declare_parameter('output_root', '')
        # sigma_min(J*) below which a result is flagged near-singular (MlccResult.near_singular)
        self.declare_parameter('near_singular_threshold', DEFAULT_NEAR_SINGULAR)
        self.bounds = declare_bounds(self)
        self.near_singular = float(self.get_parameter('near_singular_threshold').value)
        if not (np.isfinite(self.near_singular) and self.near_singular >= 0.0):
            raise ValueError('near_singular_threshold: must be finite and >= 0, got '
                             f'{self.near_singular}')
        self.output_root = Path(self.get_parameter('output_root').value or default_output_root())
        self.dask_address = str(self.get_parameter('dask_scheduler_address').value)
        self._stopping = threading.Event()
        self.declare_parameter('end_effector_frame', '')  # empty: scenario default
        name = self.get_parameter('scenario').value
        urdf = self.get_parameter('robot_description').value
        ee = str(self.get_parameter('end_effector_frame').value)
        try:
            spacecraft, body = declare_spacecraft(self), declare_spacecraft_body(self)
        except ValueError as exc:
            raise ConfigurationError(f'{self.get_fully_qualified_name()}: {exc}') from exc
        # What optimization and sweep workers build their own copy of the system from.
        self.source = ScenarioSource(str(name), str(urdf), ee, spacecraft, body)
        self.compute_scenario = load_node_scenario(self, self.source)
        self.ik_scenario = load_node_scenario(self, self.source)
        for line in (*self.compute_scenario.notes, *self.compute_scenario.warnings):
            self.get_logger().warning(line)
        self.pricing = self._calibrate()
        self.get_logger().info('limits from: ' + ', '.join(
            f'{k} {v}' for k, v in self.compute_scenario.limit_sources.items()))
        self.scenario_name = self.compute_scenario.name
        self.compute_group = MutuallyExclusiveCallbackGroup()
        self.ik_group = MutuallyExclusiveCallbackGroup()
        self.result_pub = self.create_publisher(MlccResult, 'mlcc_result', LATCHED)
        # Why goals were rejected (an action answers a rejected goal without a message).
        self.rejection_pub = self.create_publisher(String, 'goal_rejections', REJECTIONS)
        self.create_service(EvaluateMlcc, 'evaluate_mlcc', self._evaluate_mlcc,
                            callback_group=self.compute_group)
        self.create_service(CheckPayloadFeasibility, 'check_payload_feasibility',
                            self._check_feasibility, callback_group=self.compute_group)
        self.create_service(SolveInitialConfiguration, 'solve_initial_configuration',
                            self._solve_ik, callback_group=self.ik_group)
        self.create_service(CapacityVsDuration, 'capacity_vs_duration',
                            self._capacity_vs_duration, callback_group=self.compute_group)
        self.create_service(TimeOptimalTiming, 'time_optimal_timing',
                            self._time_optimal_timing, callback_group=self.compute_group)
        self.create_service(DescribeRobot, 'describe_robot', self._describe,
                            callback_group=self.ik_group)
        self.opt_group = ReentrantCallbackGroup()
        self._opt_lock = threading.Lock()
        self.create_service(OptimizeInitialConfiguration, 'optimize_initial_configuration',
                            self._optimize_service, callback_group=self.opt_group)
        # Finished goals' results are kept this long for get_result (rclpy default: 900 s).
        self.declare_parameter('action_result_timeout_s', 60.0)
        keep = float(self.get_parameter('action_result_timeout_s').value)
        if not (np.isfinite(keep) and 0.0 < keep <= 3600.0):
            raise ValueError(f'action_result_timeout_s: must be in (0, 3600] s, got {keep}')
        self.optimize_server = ActionServer(
            self, OptimizeAction, 'optimize_initial_configuration', self._optimize_execute,
            goal_callback=self._optimize_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=self.opt_group, result_timeout=int(max(1.0, keep)))
        self.sweep_server = ActionServer(
            self, AnalyzeCapacity, 'analyze_capacity', self._sweep_execute,
            goal_callback=self._sweep_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=self.opt_group, result_timeout=int(max(1.0, keep)))
        self.trajectory_server = ActionServer(
            self, OptimizeTrajectory, 'optimize_trajectory', self._trajectory_execute,
            goal_callback=self._trajectory_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=self.opt_group, result_timeout=int(max(1.0, keep)))
        self.atlas_server = ActionServer(                       # capacity atlas (issue #24)
            self, ComputeAtlas, 'compute_atlas', self._atlas_execute,
            goal_callback=lambda g: self._screen_goal(g, 'compute_atlas', self._check_atlas),
            cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=self.opt_group, result_timeout=int(max(1.0, keep)))
        self.get_logger().info(
            f"scenario '{self.scenario_name}' ({self.compute_scenario.model_file}), "
            f'{self.compute_scenario.system.n} joints; output_root {self.output_root}; '
            f'dask {self.dask_address or "off"}')
        # Everything but publish_motion_in_result is read once: later changes are refused.
        freeze_parameters(self, {'publish_motion_in_result': lambda v: ''})

    def _calibrate(self) -> Pricing:
        """Per-path costs measured on this machine and scenario (issue #31, R2)."""
        pricing = Pricing.measured(self.compute_scenario, source=self.source)
        self.get_logger().info(f'prices measured in {pricing.measured_in:.2f} s: '
                               f'{pricing.summary()}; a job worker starts in '
                               f'{pricing.job_overhead:.2f} s (priced)')
        return pricing

    def request_stop(self) -> None:
        """Shutdown: running optimizations and sweeps stop within one evaluation."""
        self._stopping.set()

    def _deadline(self, price: float) -> Deadline:
        """The stop of one service request: 2x its price, at most ``max_service_seconds``."""
        return self.pricing.deadline(self.bounds, price, 'max_service_seconds', self._stopping)

    def _job_deadline(self, price: float, goal_handle: Any) -> Deadline:
        """The stop of one job: 2x its price, at most ``max_job_seconds``, or its cancel."""
        return self.pricing.deadline(self.bounds, price, 'max_job_seconds', self._stopping,
                                     lambda: self._canceled(goal_handle))

    def _service_price(self, work: list[tuple[int, int]], tracker: Any, what: str) -> float:
        """Price of a service's tracking ``work`` (refused over ``max_service_seconds``)."""
        return self.pricing.price(self.bounds, work, self.pricing.tracker_path(tracker), what,
                                  'max_service_seconds')

    def _job_effort(self, problem: Problem, per_item_runs: int, items: int,
                    what: str, extra_runs: int = 0) -> float:
        """Price of an optimization/sweep (CPU s), refused over ``max_job_seconds``.

        ``problem``: from :func:`~ffsm_analysis.nodes.requests.job_problem` (every task field
        resolved); ``extra_runs``: runs of the master's final evaluations.
        """
        t = problem.task
        duration = (t.ee_trajectory.duration if t.ee_trajectory is not None
                    else float(t.total_time))
        samples = int(round(duration / float(t.dt))) + 1
        return self.pricing.price(self.bounds, [(per_item_runs * items + extra_runs, samples)],
                                  self.pricing.problem_path(problem), what, 'max_job_seconds')

    def _canceled(self, goal_handle: Any = None) -> bool:
        return self._stopping.is_set() or bool(
            goal_handle is not None and goal_handle.is_cancel_requested)

    # --- services ----------------------------------------------------------------------------
    def _problem(self, request: Any) -> tuple[Any, Any, TrajectoryTracker]:
        """Task, payload and tracker of a request (node defaults for empty fields)."""
        sc = self.compute_scenario
        task, payload, limits = rq.service_task(request, sc, self.bounds)
        return task, payload, TrajectoryTracker(sc.system, task, limits)

    def _bisection_runs(self, lo: float, hi: float, dt: float, lo_field: str,
                        hi_field: str) -> list[tuple[int, int]]:
        """Priced (runs, samples) of ``minimum_duration``'s bisection on [lo, hi] (0 < lo < hi)."""
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise cv.RequestError(f'{lo_field}, {hi_field}: need 0 < {lo_field} < {hi_field} s, '
                                  f'got {lo:g}, {hi:g}')
        self.bounds.samples(hi, dt)
        steps = int(np.ceil(np.log2(max((hi - lo) / dt, 2.0)))) + 2
        return [(steps, int(round(hi / dt)) + 1)]

    @error_boundary('evaluate_mlcc', in_result(MlccResult))
    def _evaluate_mlcc(self, request: EvaluateMlcc.Request,
                       response: EvaluateMlcc.Response) -> EvaluateMlcc.Response:
        sc = self.compute_scenario
        t0 = time.perf_counter()
        task, payload, tracker = self._problem(request)
        search = rq.search_from_msgs(request.search, sc, self.bounds)
        payload.check_up_to(search.lambda_upper)
        price = self._service_price([(capacity_runs(
            search.initial_step, search.max_refinements, search.lambda_upper,
            len(tracker.families)), tracker.path.samples)], tracker, 'evaluate_mlcc')
        deadline = self._deadline(price)
        try:
            res = evaluate_capacity(tracker, payload, search, self.near_singular, deadline)
        except RunCanceled as exc:
            raise RunCanceled(deadline.message()) from exc
        publish_motion = bool(self.get_parameter('publish_motion_in_result').value)
        msg = cv.mlcc_to_msg(res, task, payload, sc.system.joint_names,
                             include_motion=request.include_motion or publish_motion)
        msg.compute_time = cv.sec_to_duration(time.perf_counter() - t0)
        self._warn(msg, tracker, payload)
        self.result_pub.publish(msg)
        if not request.include_motion:
            msg.motion = type(msg.motion)()
        response.result = msg
        self.get_logger().info(
            f'MLCC: {msg.summary}; {res.evaluations} evaluations, '
            f'{time.perf_counter() - t0:.2f} s')
        return response

    @error_boundary('capacity_vs_duration', in_response)
    def _capacity_vs_duration(self, request: CapacityVsDuration.Request,
                              response: CapacityVsDuration.Response
                              ) -> CapacityVsDuration.Response:
        """Payload vs duration (``duration.py``), priced and bounded like evaluate_mlcc."""
        sc = self.compute_scenario
        response.warnings = list(sc.warnings)     # on the error path too
        task, payload, tracker = self._problem(request)
        search = rq.search_from_msgs(request.search, sc, self.bounds)
        payload.check_up_to(search.lambda_upper)
        durations = rq.durations_from_msg(request.durations, task.dt, self.bounds)
        per_run = capacity_runs(search.initial_step, search.max_refinements,
                                search.lambda_upper, len(tracker.families))
        work = [(per_run, int(round(d / task.dt)) + 1) for d in durations]
        lam = float(request.payload_lambda)
        lo, hi = float(request.min_duration), float(request.max_duration)
        if lam:
            rq.payload_coefficient(lam, payload, self.bounds, positive=True)
            work += self._bisection_runs(lo, hi, task.dt, 'min_duration', 'max_duration')
        deadline = self._deadline(self._service_price(work, tracker, 'capacity_vs_duration'))
        try:
            points = capacity_vs_duration(sc.system, task, tracker.limits, payload,
                                          durations, search, self.near_singular, deadline)
            shortest = (minimum_duration(sc.system, task, tracker.limits, payload, lam, lo,
                                         hi, deadline) if lam else None)
        except RunCanceled as exc:
            raise RunCanceled(deadline.message()) from exc
        for p in points:
            msg = cv.mlcc_to_msg(p.result, time_scaled(task, p.duration), payload,
                                 sc.system.joint_names, include_motion=False)
            response.capacities.append(DurationCapacity(duration=p.duration,
                                                        result=self._warn(msg)))
        if shortest is not None:
            response.minimum_duration = float(shortest.duration or 0.0)
            response.minimum_duration_runs = int(shortest.evaluations)
            if shortest.note:                  # the given lower end is itself feasible
                response.warnings.append(f'minimum_duration: {shortest.note}')
            if shortest.binding is not None:
                response.minimum_duration_binding = cm.binding_to_msg(
                    shortest.binding, sc.system.joint_names)
        response.error_code = response.NONE
        return response

    @error_boundary('time_optimal_timing', in_response)
    def _time_optimal_timing(self, request: TimeOptimalTiming.Request,
                             response: TimeOptimalTiming.Response) -> TimeOptimalTiming.Response:
        """Time-optimal timing (``time_optimal.py``, TOPP-RA) of the task's path at one payload.

        Priced as the reference run, one check per TOPP-RA attempt (each up to
        ``max_task_samples``) and the optional uniform-scaling bisection.
        """
        sc = self.compute_scenario
        response.warnings = list(sc.warnings)     # on the error path too
        task, payload, tracker = self._problem(request)
        lam = rq.payload_coefficient(request.payload_lambda, payload, self.bounds)
        settings = rq.time_optimal_settings(request, tracker.path.samples, self.bounds)
        lo, hi = float(request.uniform_min_duration), float(request.uniform_max_duration)
        work = [(1, tracker.path.samples), (settings.max_retries + 1, settings.max_samples)]
        if lo or hi:
            work += self._bisection_runs(lo, hi, task.dt, 'uniform_min_duration',
                                         'uniform_max_duration')
        deadline = self._deadline(self._service_price(work, tracker, 'time_optimal_timing'))
        try:
            res = time_optimal_timing(sc.system, task, tracker.limits, payload, lam,
                                      settings, deadline)
            shortest = (minimum_duration(sc.system, task, tracker.limits, payload, lam, lo,
                                         hi, deadline) if lo or hi else None)
        except RunCanceled as exc:
            raise RunCanceled(deadline.message()) from exc
        names = sc.system.joint_names
        response.feasible, response.reason = bool(res.feasible), res.reason
        response.safety, response.attempts = float(res.safety), int(res.attempts)
        if res.trajectory is not None:
            response.ee_trajectory = cv.trajectory_to_msg(res.trajectory,
                                                          sc.system.ee_frame_name)
            response.duration = float(res.duration)
            response.topp_duration = float(res.topp_duration)
        run = res.check if res.check is not None else res.reference
        response.check = self._warn(cv.feasibility_to_msg(run, lam, payload, names,
                                                          request.include_motion))
        if res.violation is not None:
            response.check.first_violation = cm.binding_to_msg(res.violation, names)
        if shortest is not None:
            response.uniform_duration = float(shortest.duration or 0.0)
            if shortest.note:
                response.check.warnings.append(f'uniform_duration: {shortest.note}')
            if shortest.binding is not None:
                response.uniform_binding = cm.binding_to_msg(shortest.binding, names)
        response.error_code = response.NONE
        self.get_logger().info(
            f'time_optimal_timing: lambda {lam:g}: '
            + (f'{res.duration:.6g} s' if res.duration else f'none ({res.reason})'))
        return response

    @error_boundary('check_payload_feasibility', in_result(FeasibilityResult))
    def _check_feasibility(self, request: CheckPayloadFeasibility.Request,
                           response: CheckPayloadFeasibility.Response
                           ) -> CheckPayloadFeasibility.Response:
        sc = self.compute_scenario
        _, payload, tracker = self._problem(request)
        lam = rq.feasibility_lambda(request, payload, self.bounds)
        deadline = self._deadline(self._service_price([(1, tracker.path.samples)], tracker,
                                                      'check_payload_feasibility'))
        try:
            res = check_feasibility(tracker, payload, lam, deadline)
        except RunCanceled as exc:
            raise RunCanceled(deadline.message()) from exc
        response.result = self._warn(cv.feasibility_to_msg(
            res, lam, payload, sc.system.joint_names, request.include_motion), tracker, payload)
        return response

    @error_boundary('solve_initial_configuration', in_response)
    def _solve_ik(self, request: SolveInitialConfiguration.Request,
                  response: SolveInitialConfiguration.Response
                  ) -> SolveInitialConfiguration.Response:
        sc = self.ik_scenario
        target, seed, base, ik = rq.ik_request(request, sc, self.bounds)
        res = solve_initial_configuration(sc.system, target, seed, base, ik.tolerance,
                                          ik.max_iterations)
        response.success = bool(res.success)
        response.q_ini = res.q.tolist() if res.success else []
        response.iterations = int(res.iterations)
        response.residual_position = float(res.residual_position)
        response.residual_orientation = float(res.residual_orientation)
        response.error_code = response.NONE if res.success else response.IK_FAILED
        response.error_msg = '' if res.success else res.message
        return response

    @error_boundary('describe_robot', in_response)
    def _describe(self, request: DescribeRobot.Request,
                  response: DescribeRobot.Response) -> DescribeRobot.Response:
        sc = self.ik_scenario
        cv.describe_to_response(describe_robot(sc, **rq.describe_request(request, sc)),
                                response)
        return response

    # --- initial-configuration optimization (Section 4) --------------------------------------
    def _optimize_goal(self, goal: OptimizeAction.Goal) -> GoalResponse:
        """Validate a goal before it is accepted (issue #25, N1): a refused goal is rejected.

        rclpy keeps every *accepted* goal's request and result until ``result_timeout``; one
        refused only after acceptance (aborted) would pin its memory that long.  The reason of
        a rejection is logged (an action has no error message for a rejected goal); the same
        request as a service call returns it.
        """
        return self._screen_goal(goal, 'optimize_initial_configuration', self._check_optimize)

    def _sweep_goal(self, goal: AnalyzeCapacity.Goal) -> GoalResponse:
        return self._screen_goal(goal, 'analyze_capacity', self._check_sweep)

    def _screen_goal(self, goal: Any, what: str, check: Any) -> GoalResponse:
        if self._opt_lock.locked():
            self.get_logger().warning(f'{what}: busy, goal rejected')
            return GoalResponse.REJECT
        try:
            check(goal)
        except Exception as exc:  # noqa: BLE001 - a goal never takes the node down
            text = f'{what}: goal rejected: {error_message(exc)}'
            self.get_logger().warning(text)
            self.rejection_pub.publish(String(data=text))
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _check_optimize(self, request: Any) -> tuple:
        """Parse and price an optimization request (raises naming the field)."""
        sc = self.compute_scenario
        problem = rq.job_problem(request, self.source, sc, self.bounds)
        settings, bounds, workers = rq.pso_from_msgs(request.pso, sc, self.bounds)
        total = int(settings.get('generations', sc.pso.get('generations', 100)))
        swarm = int(settings.get('particles', sc.pso.get('particles', 100)))
        st = problem.search
        final = capacity_runs(st.initial_step, st.max_refinements, st.lambda_upper,
                              len(problem.limits.families()))     # the best seed's breakdown
        price = self._job_effort(problem, search_runs(st.initial_step, st.max_refinements,
                                                      st.lambda_upper), swarm * total,
                                 'optimize_initial_configuration', final)
        return problem, settings, bounds, workers, total, price

    def _check_sweep(self, goal: Any) -> tuple:
        """Parse and price a sweep goal (raises naming the field); no folder is created."""
        sc = self.compute_scenario
        problem = rq.job_problem(goal, self.source, sc, self.bounds)
        n = self.bounds.count(int(goal.configurations) or 20, 'configurations',
                              'max_configurations')
        points = self.bounds.count(int(goal.lambda_grid_points) or 51, 'lambda_grid_points',
                                   'max_lambda_grid_points')
        if points < 2:
            raise cv.RequestError('lambda_grid_points: need at least 2 points')
        output_target(self.output_root, str(goal.output_dir), 'output_dir', create=False)
        st = problem.search
        price = self._job_effort(problem, search_runs(st.initial_step, st.max_refinements,
                                                      st.lambda_upper) + points, n,
                                 'analyze_capacity')
        return problem, n, points, price

    def _optimize_service(self, request: OptimizeInitialConfiguration.Request,
                          response: OptimizeInitialConfiguration.Response
                          ) -> OptimizeInitialConfiguration.Response:
        response.result = self._optimize(request, None, None)
        return response

    def _optimize_execute(self, goal_handle: Any) -> OptimizeAction.Result:
        t0 = time.perf_counter()

        def feedback(generation: int, total: int, best: float, evaluations: int) -> None:
            fb = OptimizeAction.Feedback(generation=generation, generations_total=total,
                                         best_lambda=float(best) if np.isfinite(best) else 0.0,
                                         evaluations=evaluations,
                                         elapsed=cv.sec_to_duration(time.perf_counter() - t0))
            goal_handle.publish_feedback(fb)

        result = self._optimize(goal_handle.request, feedback, goal_handle)
        if result.canceled and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif result.error_code == InitialConfigurationResult.NONE:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return OptimizeAction.Result(result=result)

    def _optimize(self, request: Any, feedback: Any, goal_handle: Any
                  ) -> InitialConfigurationResult:
        """Run one optimization (PSO over q_r, Eq. 25) unless one is already running.

        Refused up front when its predicted CPU time exceeds ``max_job_seconds``; stopped by
        cancel, node shutdown or the same deadline (wall clock), its workers terminated.
        """
        out = self._warn(self._run_optimization(request, feedback, goal_handle))
        self._warn(out.mlcc)
        return out

    @staticmethod
    def _optimization_outcome(res: Any, canceled: Deadline) -> InitialConfigurationResult:
        """The run's statistics and, for a canceled run or one without a configuration, why."""
        out = InitialConfigurationResult(
            q_r_best=np.asarray(res.q_r_best).tolist(), canceled=bool(res.canceled),
            best_value_history=[float(v) if np.isfinite(v) else 0.0 for v in res.history],
            generations_done=int(res.generations_done), evaluations=int(res.evaluations),
            wall_time=cv.sec_to_duration(res.wall_time))
        if res.canceled:
            out.error_code = InitialConfigurationResult.CANCELED
            why = canceled.message()
            out.error_msg = (f'{why}; the fields hold the best so far'
                             if res.generations_done else
                             f'{why} before the first generation was evaluated')
        elif res.q_ini_best is None or res.mlcc is None:
            out.error_code = InitialConfigurationResult.IK_FAILED
            out.error_msg = ('task.ee_pose_ini: no particle reached x_e_ini by inverse '
                             f'kinematics ({res.ik_failures} failures)')
        return out

    def _run_optimization(self, request: Any, feedback: Any, goal_handle: Any
                          ) -> InitialConfigurationResult:
        if not self._opt_lock.acquire(blocking=False):
            return InitialConfigurationResult(
                error_code=InitialConfigurationResult.BUSY,
                error_msg='an initial-configuration optimization is already running')
        try:
            sc = self.compute_scenario
            problem, settings, bounds, workers, total, price = self._check_optimize(request)
            workers = workers or self.bounds.max_workers
            minimize = settings.pop('minimize', False)
            scenario = self.source
            canceled = self._job_deadline(price, goal_handle)

            def progress(generation: int, best: float, evaluations: int, _elapsed: float) -> bool:
                if feedback is not None:
                    feedback(generation, total, best, evaluations)
                return bool(canceled())

            executor = job_executor(workers, self.dask_address, scenario)
            try:
                res = optimize_initial_configuration(
                    problem, settings, executor, progress, minimize=minimize, bounds=bounds,
                    cancel=canceled, breakdown=self.near_singular)
            finally:
                # A canceled (or timed-out) job's workers are terminated, not waited for.
                executor.close(terminate=canceled())
            out = self._optimization_outcome(res, canceled)
            if res.q_ini_best is None or res.mlcc is None:
                return out
            task = problem.task_of(res.q_ini_best)
            out.q_ini = res.q_ini_best.tolist()
            out.mlcc = self._warn(cv.mlcc_to_msg(res.mlcc, task, problem.payload,
                                                 sc.system.joint_names, include_motion=True))
            self.result_pub.publish(out.mlcc)     # the planner republishes its motion
            if not request.include_motion:
                out.mlcc.motion = type(out.mlcc.motion)()
            self.get_logger().info(
                f'optimization: best lambda_max = {res.lambda_best:.4f} after '
                f'{res.generations_done} generations, {res.evaluations} evaluations, '
                f'{res.wall_time:.1f} s{" (canceled)" if res.canceled else ""}')
            return out
        except Exception as exc:  # noqa: BLE001 - a request never takes the node down
            return InitialConfigurationResult(
                error_code=self._report(exc, 'optimize_initial_configuration'),
                error_msg=error_message(exc))
        finally:
            self._opt_lock.release()

    # --- load-carrying capacity sweeps (Section 5, Figures 10-11) ----------------------------
    def _sweep_execute(self, goal_handle: Any) -> AnalyzeCapacity.Result:
        """N random IK configurations, each with its MLCC and constraint curves."""
        t0 = time.perf_counter()

        def run(result: AnalyzeCapacity.Result) -> bool:
            goal = goal_handle.request
            problem, n, points, price = self._check_sweep(goal)
            target = output_target(self.output_root, str(goal.output_dir), 'output_dir')
            canceled = self._job_deadline(price, goal_handle)

            def progress(done: int, total: int, _elapsed: float) -> None:
                goal_handle.publish_feedback(AnalyzeCapacity.Feedback(
                    configurations_done=done, configurations_total=total,
                    elapsed=cv.sec_to_duration(time.perf_counter() - t0)))

            scenario = self.source
            executor = job_executor(self.bounds.max_workers, self.dask_address, scenario)
            try:
                r = configuration_sweep(problem, n, int(goal.seed), lambda_grid(points),
                                        executor, progress, canceled)
            finally:
                executor.close(terminate=canceled())
            cv.sweep_to_result(r, result)
            # Staged, then moved in without following links; sweep.json last (complete).
            # A stopped sweep gets its data, not its figures (matplotlib: seconds to answer).
            write = ((lambda d: [write_json(r.to_dict(), Path(d) / 'sweep.json')])
                     if r.canceled else (lambda d: write_sweep_outputs(r, d)))
            result.output_dir = str(target.write(write, last='sweep.json'))
            if r.canceled:
                result.error_code = AnalyzeCapacity.Result.CANCELED
                result.error_msg = canceled.message()
            return bool(r.canceled)

        return self._job(goal_handle, AnalyzeCapacity.Result(), 'analyze_capacity', run)

    # --- capacity atlas (issue #24): goals x orientations x configurations ----------------------
    def _check_atlas(self, goal: Any) -> tuple[AtlasSpec, int, float]:
        """Parse and price an atlas goal (raises naming the field); nothing is computed."""
        spec = rq.atlas_spec(goal, self.source, self.compute_scenario, self.bounds)
        n = len(spec.configurations) + spec.ik_seeds
        n *= len(spec.orientations) * spec.grid.size
        if not str(goal.output_name):
            raise cv.RequestError('output_name: required (the store folder, also to resume)')
        # an existing store without resume, or an unreadable manifest: refused at goal time
        check_store(output_target(self.output_root, str(goal.output_name), 'output_name',
                                  create=False), bool(goal.resume))
        st = spec.problem.search
        runs = (capacity_runs(st.initial_step, st.max_refinements, st.lambda_upper, 6)
                if goal.breakdown else search_runs(st.initial_step, st.max_refinements,
                                                   st.lambda_upper))
        # + the chunk-size measurement (two cells) and the IK of the seeds in this process
        price = self._job_effort(spec.problem, runs, n + 2, 'compute_atlas')
        return spec, n, price

    def _atlas_execute(self, goal_handle: Any) -> ComputeAtlas.Result:
        """Compute or resume an atlas into ``output_root/output_name`` (Parquet chunks)."""
        t0 = time.perf_counter()

        def run(result: ComputeAtlas.Result) -> bool:
            goal = goal_handle.request
            spec, _, price = self._check_atlas(goal)
            target = output_target(self.output_root, str(goal.output_name), 'output_name')
            canceled = self._job_deadline(price, goal_handle)

            def progress(done: int, total: int, best: float, _elapsed: float,
                         computed: int) -> None:
                t = time.perf_counter() - t0
                rate = computed / t if t > 0 else 0.0
                goal_handle.publish_feedback(ComputeAtlas.Feedback(
                    cells_done=done, cells_total=total,
                    best_lambda_max=float(best) if np.isfinite(best) else 0.0,
                    cells_per_second=rate, elapsed=cv.sec_to_duration(t),
                    eta=cv.sec_to_duration((total - done) / rate if rate > 0 else 0.0)))

            executor = job_executor(self.bounds.max_workers, self.dask_address, self.source)
            try:
                r = run_atlas(spec, target, executor, resume=bool(goal.resume),
                              progress=progress, cancel=canceled)
            except RunCanceled:         # in the chunk-size measurement, before any chunk
                result.error_code = ComputeAtlas.Result.CANCELED
                result.error_msg = f'{canceled.message()} before the first chunk'
                return True
            finally:
                executor.close(terminate=canceled())
            s = r.summary
            result.store_path = str(r.path)
            result.cells_total, result.cells_done = r.n_cells, r.cells_done
            result.cells_computed, result.chunk_size = r.cells_computed, r.chunk_size
            result.ik_failures = r.ik_failures
            result.competent = int(s.get('competent', 0))
            result.goals_reachable = int(s.get('goals_reachable', 0))
            result.best_lambda_max = float(r.best_lambda) if np.isfinite(r.best_lambda) else 0.0
            result.median_lambda_max = float(s.get('median_lambda_max', 0.0))
            result.summary_json = json.dumps(s) if s else ''
            if r.canceled:
                result.error_code = ComputeAtlas.Result.CANCELED
                result.error_msg = (f'{canceled.message()}; {r.cells_done} of {r.n_cells} cells '
                                    'stored (resume: true finishes it)')
            return bool(r.canceled)

        return self._job(goal_handle, ComputeAtlas.Result(), 'compute_atlas', run)


    # --- maximum-payload trajectory between two poses (issue #21) ----------------------------
    def _trajectory_goal(self, goal: OptimizeTrajectory.Goal) -> GoalResponse:
        return self._screen_goal(goal, 'optimize_trajectory', self._check_trajectory)

    def _check_trajectory(self, goal: Any) -> tuple[tg.TrajectoryGoal, float]:
        """Parse and price an optimize_trajectory goal (raises naming the field)."""
        g = tg.parse_goal(goal, self.compute_scenario, self.bounds)
        runs, samples = tg.goal_runs(g)
        path = self.pricing.task_path(int(g.task.mode), float(g.task.feedback_gain),
                                      g.task.momentum, g.task.redundancy, g.limits,
                                      getattr(g.task.base_control, 'mode', 'free_floating'))
        price = self.pricing.price(self.bounds, [(runs, samples)], path, 'optimize_trajectory',
                                   'max_job_seconds')
        return g, price

    def _trajectory_execute(self, goal_handle: Any) -> OptimizeTrajectory.Result:
        """CMA-ES / PSO over free paths, each candidate scored by the MLCC search."""
        t0 = time.perf_counter()

        def run(result: OptimizeTrajectory.Result) -> bool:
            sc = self.compute_scenario
            g, price = self._check_trajectory(goal_handle.request)
            canceled = self._job_deadline(price, goal_handle)

            def progress(evaluations: int, best: float, _elapsed: float) -> bool:
                goal_handle.publish_feedback(OptimizeTrajectory.Feedback(
                    evaluations=evaluations, evaluations_total=g.settings.budget,
                    best_lambda=float(best),
                    elapsed=cv.sec_to_duration(time.perf_counter() - t0)))
                return bool(canceled())

            problem = g.problem(self.source)
            executor = job_executor(self.bounds.max_workers, self.dask_address, self.source)
            try:
                res = optimize_trajectory(problem, g.task.q_ini, g.space, g.payload, g.search,
                                          g.settings, executor, progress, canceled,
                                          self.near_singular)
            finally:
                executor.close(terminate=canceled())
            traj = tg.round_trip(res.trajectory)
            result.ee_trajectory = tg.trajectory_to_msg(traj)
            mlcc = self._read_back_mlcc(g, traj, res, canceled)
            if mlcc is None:                # stopped before the best path's MLCCs were known
                tg.result_to_msg(res, result)
                result.canceled, result.error_code = True, result.CANCELED
                result.error_msg = (f'{canceled.message()}; ee_trajectory and the counts hold '
                                    'the best path so far, its MLCC was not computed')
                return True
            task = dataclasses.replace(g.task, ee_trajectory=traj)
            names, motion = sc.system.joint_names, bool(goal_handle.request.include_motion)
            result.mlcc = self._warn(cv.mlcc_to_msg(mlcc, task, g.payload, names, True))
            self.result_pub.publish(result.mlcc)     # the planner republishes its motion
            if not motion:
                result.mlcc.motion = type(result.mlcc.motion)()
            result.straight_mlcc = self._warn(cv.mlcc_to_msg(res.straight, g.task, g.payload,
                                                             names, motion))
            result.straight_same_duration_mlcc = self._warn(cv.mlcc_to_msg(
                res.straight_same_duration, g.task, g.payload, names, motion))
            tg.result_to_msg(res, result)
            self.get_logger().info(
                f'optimize_trajectory: lambda_max {mlcc.lambda_max:.4f} vs straight '
                f'{res.straight.lambda_max:.4f} ({result.gain:.2f}x) after {res.evaluations} '
                f'candidates, {res.wall_time:.1f} s{" (canceled)" if res.canceled else ""}')
            if res.canceled:
                result.error_code = result.CANCELED
                result.error_msg = f'{canceled.message()}; the fields hold the best so far'
            return bool(res.canceled)

        return self._job(goal_handle, OptimizeTrajectory.Result(), 'optimize_trajectory', run)

    def _read_back_mlcc(self, g: tg.TrajectoryGoal, traj: Any, res: Any,
                        canceled: Deadline) -> Any:
        """The MLCC of the trajectory as the client reads it back (None: stopped first).

        What the client gets is the message: its MLCC is recomputed from the trajectory as read
        back from it (ns times, quaternions), so feeding it back reproduces it.  Priced (the
        fourth final evaluation) and stopped by the job's cancel and deadline.
        """
        if res.mlcc is None:
            return None
        task = dataclasses.replace(g.task, ee_trajectory=traj)
        stop = final_cancel(canceled, bool(res.canceled))
        tracker = TrajectoryTracker(self.compute_scenario.system, task, g.limits)
        try:
            res.mlcc = (evaluate_mlcc(tracker, g.payload, g.search, cancel=stop) if res.canceled
                        else evaluate_capacity(tracker, g.payload, g.search,
                                               self.near_singular, stop))
        except RunCanceled:
            res.canceled = True
            return None
        return res.mlcc

    def _job(self, goal_handle: Any, result: Any, what: str, run: Any) -> Any:
        """One analysis job at a time (BUSY otherwise), behind one error boundary.

        ``run(result)`` fills ``result`` and returns whether the job stopped early; the goal
        then ends canceled (the client's cancel) or aborted (the deadline, a shutdown, an error:
        not a client's cancel), else succeeded.
        """
        self._warn(result)
        if not self._opt_lock.acquire(blocking=False):
            result.error_code = result.BUSY
            result.error_msg = 'another analysis job (atlas, sweep or optimization) is running'
            goal_handle.abort()
            return result
        try:
            stopped = run(result)
        except Exception as exc:  # noqa: BLE001 - a goal never takes the node down
            result.error_code = self._report(exc, what)
            result.error_msg = error_message(exc)
            stopped = None
        finally:
            self._opt_lock.release()
        if stopped is None or (stopped and not goal_handle.is_cancel_requested):
            goal_handle.abort()
        elif stopped:
            goal_handle.canceled()
        else:
            goal_handle.succeed()
        return result

    def _warn(self, msg: Any, tracker: Any = None, payload: Any = None) -> Any:
        """Copy the model's warnings (``Scenario.warnings``) into a result message.

        With the request's ``tracker``: also whether its initial configuration is in collision.
        """
        msg.warnings = list(self.compute_scenario.warnings)
        collision = tracker.collision_warning(payload) if tracker is not None else None
        if collision:
            msg.warnings.append(collision)
        return msg

    def _report(self, exc: BaseException, service: str) -> int:
        code = error_kind(exc)
        if code == MlccResult.INTERNAL_ERROR:
            self.get_logger().error(f'{service}: {error_message(exc)}\n'
                                    f'{error_message(traceback.format_exc(), 4000)}')
        else:
            self.get_logger().warning(f'{service}: rejected: {error_message(exc)}')
        return code


def main(args: list[str] | None = None) -> None:
    """Run the analysis node under a multi-threaded executor."""
    spin(AnalysisNode, 4, args)


if __name__ == '__main__':
    main()
