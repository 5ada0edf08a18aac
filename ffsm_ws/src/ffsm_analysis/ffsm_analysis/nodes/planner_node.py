"""Planner node: tracking motion of a task and payload as ROS trajectories, with playback.

* ``/ffsm/plan_motion`` (``ffsm_msgs/srv/PlanMotion``): plans the motion at a payload coefficient;
* subscribes to ``/ffsm/mlcc_result`` and republishes the motion at lambda_max of each result;
* publishes ``/ffsm/joint_trajectory`` (``trajectory_msgs/JointTrajectory``) and
  ``/ffsm/base_trajectory`` (``trajectory_msgs/MultiDOFJointTrajectory``, base pose and twist in
  the inertial frame) as latched topics (reliable, transient local);
* optional playback (parameter ``playback_rate``: 0 off, 1 real time, 10 ten times faster) as
  ``/ffsm/joint_states`` (``sensor_msgs/JointState``) and ``/ffsm/base_pose``
  (``geometry_msgs/PoseStamped``);
* ``/ffsm/robot_description`` (``std_msgs/String``, latched): the model as URDF, for RViz and
  Foxglove;
* ``/ffsm/markers`` (``visualization_msgs/MarkerArray``, latched): the end-effector path, the
  payload at lambda_max and the binding point of each published motion;
* parameter ``record_bag`` (a folder; empty = off): each published motion is also written as a
  rosbag2 in MCAP, ``<record_bag>/motion_NNN`` (``nodes/bag.py``);
* parameter ``end_effector_frame`` (empty = the scenario's): the frame whose path is drawn;
* parameters ``spacecraft_*``, ``mount_*`` (as the analysis node's): the mounted model, whose
  URDF (with the ``spacecraft`` root link) is the published ``robot_description``.
* ``/tf`` and ``/tf_static`` (``tf2_msgs/TFMessage``, the standard TF topics, not namespaced):
  ``frame_id`` (inertial) -> the base link -> every link of ``robot_description`` from the
  model's forward kinematics (``link_tree.py``): per playback sample (stamped as its joint
  state), and otherwise the last pose held, republished every ``tf_hold_period`` s (default 1;
  0 = only when it changes) so that RViz shows the robot at any time; the fixed joints once on
  ``/tf_static`` (latched).  The held pose starts as the scenario's default configuration and
  is the last sample of each published motion.  Without the ``tf2_msgs`` package the node runs
  without TF and says so.
"""

from __future__ import annotations

import math
from pathlib import Path
import threading
import traceback
from typing import Any

from geometry_msgs.msg import Point, PoseStamped, TransformStamped
import numpy as np
import pinocchio as pin
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from ffsm_analysis.capacity.mlcc import check_feasibility
from ffsm_analysis.model.link_tree import LinkTree
from ffsm_analysis.model.scene import motion_scene, robot_description_text
from ffsm_analysis.motion import kernel
from ffsm_analysis.motion.tracking import RunCanceled, TrajectoryTracker
from ffsm_analysis.nodes import (
    ConfigurationError,
    Deadline,
    error_message,
    freeze_parameters,
    spin,
)
from ffsm_analysis.nodes import conversions as cv
from ffsm_analysis.nodes import requests as rq
from ffsm_analysis.nodes.analysis_node import (
    LATCHED,
    declare_bounds,
    declare_spacecraft,
    declare_spacecraft_body,
    error_kind,
    load_node_scenario,
)
from ffsm_analysis.nodes.motion_check import ResultGate, verify_result
from ffsm_analysis.nodes.origin import Origin, OriginSubscription
from ffsm_analysis.scenario.config import ScenarioSource
from ffsm_analysis.study.outputs import default_output_root, output_target
from ffsm_msgs.msg import MlccResult, MotionPlan
from ffsm_msgs.srv import PlanMotion

# tf2_ros' broadcaster profiles: /tf a stream, /tf_static latched.
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
TF_STATIC_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


class PlannerNode(Node):
    """Plans and publishes tracking motions."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault('namespace', 'ffsm')
        super().__init__('planner', **kwargs)
        self.declare_parameter('scenario', 'paper')
        self.declare_parameter('robot_description', '')
        self.declare_parameter('playback_rate', 0.0)
        self.declare_parameter('frame_id', 'inertial')
        self.declare_parameter('end_effector_frame', '')
        self.declare_parameter('record_bag', '')
        self.declare_parameter('output_root', '')     # record_bag lies inside it
        # The node whose mlcc_result the planner republishes (same namespace), see _on_result.
        self.declare_parameter('analysis_node', 'analysis')
        self.analysis_node = str(self.get_parameter('analysis_node').value)
        # Infeasible motions (plan_motion {publish: true}, results) are not published unless
        # the operator allows it (issue #31, R1; read-only like every start-up parameter).
        self.declare_parameter('publish_infeasible', False)
        self.publish_infeasible = bool(self.get_parameter('publish_infeasible').value)
        self.rejected_results = 0
        self.last_rejection = ''
        self.result_gate = ResultGate(self, self.analysis_node)
        urdf = self.get_parameter('robot_description').value
        try:
            spacecraft, body = declare_spacecraft(self), declare_spacecraft_body(self)
        except ValueError as exc:
            raise ConfigurationError(f'{self.get_fully_qualified_name()}: {exc}') from exc
        self.scenario = load_node_scenario(self, ScenarioSource(
            str(self.get_parameter('scenario').value), str(urdf),
            str(self.get_parameter('end_effector_frame').value), spacecraft, body))
        self.frame_id = str(self.get_parameter('frame_id').value)
        self.bounds = declare_bounds(self)
        self.ee_frame = str(self.get_parameter('end_effector_frame').value)
        if self.ee_frame and self.scenario.system.model.getFrameId(self.ee_frame) >= len(
                self.scenario.system.model.frames):
            raise ValueError(f'end_effector_frame: no frame {self.ee_frame!r} in the model')
        self.description = String(data=self.scenario.urdf_text or robot_description_text(
            self.scenario.model_file, urdf))
        self.description_pub = self.create_publisher(String, 'robot_description', LATCHED)
        self.description_pub.publish(self.description)
        self.marker_pub = self.create_publisher(MarkerArray, 'markers', LATCHED)
        self.bags: list[Path] = []
        self.bag_folder = self._bag_folder()
        group = MutuallyExclusiveCallbackGroup()
        self.joint_pub = self.create_publisher(JointTrajectory, 'joint_trajectory', LATCHED)
        self.base_pub = self.create_publisher(MultiDOFJointTrajectory, 'base_trajectory',
                                              LATCHED)
        self.state_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.pose_pub = self.create_publisher(PoseStamped, 'base_pose', 10)
        self.create_service(PlanMotion, 'plan_motion', self._plan, callback_group=group)
        self._subscribe_results(group)
        self._lock = threading.Lock()
        self._playback: MotionPlan | None = None
        self._cursor = 0
        self._timer = None
        self.published = 0
        self.declare_parameter('tf_hold_period', 1.0)
        self._setup_tf()
        # playback_rate is read per motion (validated when set); the rest once, at start-up.
        freeze_parameters(self, {'playback_rate': _valid_rate})

    def _subscribe_results(self, group: Any) -> None:
        """``mlcc_result`` with each message's publisher GID (:mod:`nodes.origin`)."""
        try:
            self.results_sub = OriginSubscription(self, MlccResult, 'mlcc_result', LATCHED,
                                                  self._on_result, callback_group=group)
        except (OSError, AttributeError) as exc:
            self.results_sub = None
            self.get_logger().error(f'mlcc_result: no publisher identity per message ({exc}): '
                                    'results are not republished')
            self.create_subscription(MlccResult, 'mlcc_result', self._on_result, LATCHED,
                                     callback_group=group)

    def destroy_node(self) -> None:
        """Also free the results subscription (a waitable, which Node.destroy_node keeps)."""
        if getattr(self, 'results_sub', None) is not None:
            self.results_sub.destroy()
            self.results_sub = None
        super().destroy_node()

    # --- TF ----------------------------------------------------------------------------------
    def _setup_tf(self) -> None:
        """/tf_static once, the held pose on /tf now and every ``tf_hold_period`` seconds."""
        self.tf_pub = self.tf_static_pub = self.tf_tree = None
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.get_logger().warning(
                'tf2_msgs is not installed: no /tf and /tf_static (ROS: the tf2_msgs package; '
                'the wheel path: make cli installs it into ffsm_ws/build/ros2cli)')
            return
        sc = self.scenario
        try:
            self.tf_tree = LinkTree.from_urdf(self.description.data, sc.system)
        except Exception as exc:  # noqa: BLE001 - an odd URDF must not stop the planner
            self.get_logger().warning(f'robot_description: no TF tree ({exc})')
            return
        if self.tf_tree.skipped:
            self.get_logger().warning(f'TF: links not in the model: {self.tf_tree.skipped}')
        self._tf_type = TFMessage
        self.tf_pub = self.create_publisher(TFMessage, '/tf', TF_QOS)
        self.tf_static_pub = self.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)
        stamp = self.get_clock().now().to_msg()
        self.tf_static_pub.publish(self._tf_message(
            self.tf_tree.static_transforms(sc.system), stamp))
        default = sc.configuration(sc.default_configuration)
        self._held = (default, sc.base_pose_ini)
        self.publish_tf(*self._held, stamp)
        period = float(self.get_parameter('tf_hold_period').value)
        if period > 0.0:
            self.create_timer(period, self._hold_tf)

    def _tf_message(self, transforms: list, stamp: Any) -> Any:
        msg = self._tf_type()
        for parent, child, m in transforms:
            ts = TransformStamped(child_frame_id=child, transform=cv.se3_to_transform(m))
            ts.header.frame_id, ts.header.stamp = parent, stamp
            msg.transforms.append(ts)
        return msg

    def publish_tf(self, q_m: np.ndarray, base: Any, stamp: Any) -> None:
        """/tf of configuration ``q_m`` with the base at ``base`` (pin.SE3), inertial frame."""
        if self.tf_pub is None:
            return
        self.tf_pub.publish(self._tf_message(self.tf_tree.moving_transforms(
            self.scenario.system, np.asarray(q_m, dtype=float), base, self.frame_id), stamp))

    def _hold_tf(self) -> None:
        with self._lock:
            if self._playback is not None:
                return
            held = self._held
        self.publish_tf(*held, self.get_clock().now().to_msg())

    def _sample(self, motion: MotionPlan, k: int) -> tuple[np.ndarray, Any]:
        """Joint values and base pose (pin.SE3) of sample ``k`` of a motion message."""
        tf = motion.base_trajectory.points[k].transforms[0]
        base = cv.pose_to_se3(cv.transform_to_pose(tf), 'base')
        return np.asarray(motion.joint_trajectory.points[k].positions, dtype=float), base

    def _plan(self, request: PlanMotion.Request,
              response: PlanMotion.Response) -> PlanMotion.Response:
        sc = self.scenario
        try:
            task = rq.task_from_msg(request.task, sc, self.bounds)
            payload = rq.payload_from_msgs(request.payload, sc, self.bounds)
            lam = rq.payload_coefficient(request.payload_lambda, payload, self.bounds)
            tracker = TrajectoryTracker(sc.system, task, sc.limits)
            self.bounds.effort(1, tracker.path.samples, kernel.tracker_cost_path(tracker),
                               'plan_motion', 'max_service_seconds')
            deadline = Deadline(self.bounds.max_service_seconds, 'max_service_seconds')
            try:
                res = check_feasibility(tracker, payload, lam, deadline)
            except RunCanceled as exc:
                raise RunCanceled(deadline.message()) from exc
            response.motion = cv.motion_to_msg(res, sc.system.joint_names, self.frame_id)
            response.error_code = response.NONE
            if request.publish and not (res.feasible or self.publish_infeasible):
                raise cv.RequestError(
                    'publish: the motion is not feasible (MotionPlan.feasible false), not '
                    'published (node parameter publish_infeasible); the motion is in the '
                    'response')
            if request.publish:
                self.publish_motion(response.motion, lam, payload.mass_of(lam))
        except Exception as exc:  # noqa: BLE001 - a request never takes the node down
            response.error_code = error_kind(exc)
            response.error_msg = error_message(exc)
            if response.error_code == response.INTERNAL_ERROR:
                self.get_logger().error(error_message(traceback.format_exc(), 4000))
        return response

    def _on_result(self, msg: MlccResult, origin: Origin | None = None) -> None:
        """Republish the motion of an analysis result, if it is one (issues #25 N2, #31 R1).

        Any peer can publish on ``mlcc_result``; a message is taken only when it was sent by
        the configured analysis node (``analysis_node``; the publisher GID of its reception,
        ``origin``), is no replay, and its motion is well formed and physical at every sample
        on this node's model (:mod:`nodes.motion_check`).  Anything else is logged (capped)
        and dropped; no message can stop the node.
        """
        try:
            # Only whole motions go onto the latched trajectories; a prefix that ends at the
            # first violation is not a plan anyone should execute (it stays flagged in the
            # MlccResult).
            if msg.error_code != MlccResult.NONE or not msg.motion.joint_trajectory.points:
                return
            if not msg.motion.complete:
                self.get_logger().warning('mlcc_result: motion incomplete, not republished')
                return
            self._check_result(msg, origin)
            self.publish_motion(msg.motion, msg.lambda_max, msg.payload_mass, msg.binding)
            self.result_gate.accepted(origin)
        except Exception as exc:  # noqa: BLE001 - a message never takes the node down
            self.rejected_results += 1
            self.last_rejection = error_message(exc)
            self.get_logger().warning(f'mlcc_result: ignored: {self.last_rejection}')

    def _check_result(self, msg: MlccResult, origin: Origin | None = None) -> dict[str, float]:
        """Raise (naming why) unless ``msg`` comes from our analysis node and is physical."""
        topic = self.resolve_topic_name('mlcc_result')
        self.result_gate.identity(topic, origin)
        self.result_gate.fresh(origin)
        return verify_result(msg, self.scenario.system, self.bounds.max_task_samples,
                             self.publish_infeasible)

    def publish_motion(self, motion: MotionPlan, lam: float = float('nan'),
                       mass: float = float('nan'), binding: Any = None) -> None:
        """Publish the latched trajectories and markers, record a bag, (re)start the playback."""
        now = self.get_clock().now()
        stamp = now.to_msg()
        motion.joint_trajectory.header.stamp = stamp
        motion.joint_trajectory.header.frame_id = self.frame_id
        motion.base_trajectory.header.stamp = stamp
        motion.base_trajectory.header.frame_id = self.frame_id
        self.joint_pub.publish(motion.joint_trajectory)
        self.base_pub.publish(motion.base_trajectory)
        markers = self.markers(motion, lam, mass, binding)
        self.marker_pub.publish(markers)
        self.published += 1
        if self.bag_folder is not None:
            try:
                self.bags.append(self.record(self.bag_folder, motion, markers,
                                             now.nanoseconds))
                self.get_logger().info(f'motion recorded: {self.bags[-1]}')
            except Exception:  # noqa: BLE001 - a full disk must not stop the publishing
                self.get_logger().error(f'record_bag: {traceback.format_exc()}')
        rate = float(self.get_parameter('playback_rate').value)
        pts = motion.joint_trajectory.points
        if self.tf_pub is not None and pts:
            with self._lock:
                self._held = self._sample(motion, len(pts) - 1)
                held = self._held
            if not (rate > 0.0 and len(pts) > 1):
                self.publish_tf(*held, stamp)
        if rate > 0.0 and len(pts) > 1:
            dt = cv.duration_to_sec(pts[1].time_from_start) - cv.duration_to_sec(
                pts[0].time_from_start)
            with self._lock:
                self._playback, self._cursor = motion, 0
                if self._timer is not None:
                    self.destroy_timer(self._timer)
                self._timer = self.create_timer(max(dt / rate, 1e-3), self._tick)

    def _bag_folder(self) -> Path | None:
        """The bag folder: ``record_bag`` inside ``output_root`` (issue #25, N5).

        A relative name, or an absolute folder that lies inside the root; anything else stops
        the node's start.
        """
        name = str(self.get_parameter('record_bag').value).strip()
        if not name:
            return None
        root = Path(str(self.get_parameter('output_root').value) or default_output_root())
        try:
            if Path(name).is_absolute():
                real, real_root = Path(name).resolve(), root.resolve()
                if real != real_root and real_root not in real.parents:
                    raise ValueError(f'{name!r} is outside output_root {str(real_root)!r}')
                root.mkdir(parents=True, exist_ok=True)
                name = str(real.relative_to(real_root)) if real != real_root else ''
                if not name:
                    return real_root
            return output_target(root, name, 'record_bag').path
        except ValueError as exc:
            raise ConfigurationError(f'{self.get_fully_qualified_name()}: record_bag: {exc}'
                                     ) from exc

    def scene(self, motion: MotionPlan):
        """Forward kinematics (EE, payload) of a motion message."""
        pts = motion.joint_trajectory.points
        times = np.array([cv.duration_to_sec(p.time_from_start) for p in pts])
        q = np.array([list(p.positions) for p in pts])
        base = np.array([[tf.translation.x, tf.translation.y, tf.translation.z, tf.rotation.x,
                          tf.rotation.y, tf.rotation.z, tf.rotation.w]
                         for tf in (p.transforms[0] for p in motion.base_trajectory.points)])
        return motion_scene(self.scenario.system, times, q, base, self.scenario.payload.com,
                            self.ee_frame)

    def markers(self, motion: MotionPlan, lam: float, mass: float,
                binding: Any = None) -> MarkerArray:
        """EE path (line strip), payload at the end of the motion, binding point (spheres)."""
        sc = self.scene(motion)
        stamp = motion.joint_trajectory.header.stamp
        out = MarkerArray()

        def marker(ns: str, kind: int, rgba: tuple, scale: float) -> Marker:
            m = Marker(ns=ns, id=len(out.markers), type=kind, action=Marker.ADD)
            m.header.frame_id, m.header.stamp = self.frame_id, stamp
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = scale
            m.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
            out.markers.append(m)
            return m

        def point(p: np.ndarray) -> Point:
            return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))

        path = marker('ee_path', Marker.LINE_STRIP, (0.1, 0.4, 1.0, 1.0), 0.05)
        path.points = [point(p) for p in sc.ee]
        pay = marker('payload', Marker.SPHERE, (1.0, 0.6, 0.0, 0.8), 0.8)
        pay.pose.position = point(sc.payload[-1])
        text = marker('payload', Marker.TEXT_VIEW_FACING, (1.0, 1.0, 1.0, 1.0), 0.4)
        text.pose.position = point(sc.payload[-1] + [0.0, 0.0, 1.0])
        text.text = f'lambda_max {lam:.4f} ({mass:.0f} kg)'
        if binding is not None and binding.kind != binding.KIND_NONE:
            k = int(np.argmin(np.abs(sc.times - binding.time)))
            bind = marker('binding', Marker.SPHERE, (1.0, 0.1, 0.1, 1.0), 0.4)
            bind.pose.position = point(sc.ee[k])
            label = marker('binding', Marker.TEXT_VIEW_FACING, (1.0, 0.3, 0.3, 1.0), 0.4)
            label.pose.position = point(sc.ee[k] + [0.0, 0.0, 0.8])
            label.text = f'binding: {binding.kind_name} {binding.name} t={binding.time:.1f} s'
        self.geometry_markers(motion, marker, binding)
        return out

    def geometry_markers(self, motion: MotionPlan, marker: Any, binding: Any = None) -> None:
        """The collision objects at the end of the motion (issue #30); the binding pair red."""
        pts, base_pts = motion.joint_trajectory.points, motion.base_trajectory.points
        if not pts or not base_pts:
            return
        system = self.scenario.system
        tf = base_pts[-1].transforms[0]
        q = np.r_[[tf.translation.x, tf.translation.y, tf.translation.z, tf.rotation.x,
                   tf.rotation.y, tf.rotation.z, tf.rotation.w], list(pts[-1].positions)]
        scene = system.collision_scene(self.scenario.payload)
        hit = set()
        if binding is not None and binding.kind == binding.KIND_CLEARANCE:
            hit = set(str(binding.name).split(' | '))
        for obj, pose in scene.world_placements(system.model, system.model.createData(), q):
            for kind, scale, offset in geometry_marker_shapes(obj.shape):
                rgba = ((1.0, 0.1, 0.1, 0.9) if obj.name in hit else
                        GEOMETRY_COLOURS.get(obj.role, (0.7, 0.7, 0.7, 0.5)))
                m = marker('collision_' + obj.role, kind, rgba, 1.0)
                m.scale.x, m.scale.y, m.scale.z = (float(v) for v in scale)
                p = pose * offset
                m.pose = cv.se3_to_pose(p)
                m.text = obj.name
                if kind == Marker.MESH_RESOURCE:
                    m.mesh_resource = 'file://' + obj.shape.mesh

    def record(self, folder: Path, motion: MotionPlan, markers: MarkerArray,
               t0_ns: int) -> Path:
        """Write the motion (trajectories, markers, model, sampled states) as an MCAP bag."""
        from ffsm_analysis.nodes.bag import write_bag

        k = 0
        while (folder / f'motion_{k:03d}').exists():
            k += 1
        msgs: list[tuple[str, int, Any]] = [
            ('/ffsm/robot_description', t0_ns, self.description),
            ('/ffsm/joint_trajectory', t0_ns, motion.joint_trajectory),
            ('/ffsm/base_trajectory', t0_ns, motion.base_trajectory),
            ('/ffsm/markers', t0_ns, markers)]
        for i, _ in enumerate(motion.joint_trajectory.points):
            js, ps = self._states(motion, i, None)
            t = t0_ns + int(round(cv.duration_to_sec(
                motion.joint_trajectory.points[i].time_from_start) * 1e9))
            sec, nsec = divmod(t, 1_000_000_000)
            js.header.stamp.sec = ps.header.stamp.sec = sec
            js.header.stamp.nanosec = ps.header.stamp.nanosec = nsec
            msgs += [('/ffsm/joint_states', t, js), ('/ffsm/base_pose', t, ps)]
        latched = {'/ffsm/robot_description', '/ffsm/joint_trajectory', '/ffsm/base_trajectory',
                   '/ffsm/markers'}
        return write_bag(folder / f'motion_{k:03d}', msgs, latched)

    def _states(self, motion: MotionPlan, k: int, now: Any) -> tuple[JointState, PoseStamped]:
        """JointState and base PoseStamped of sample ``k``."""
        pts = motion.joint_trajectory.points
        js = JointState(name=list(motion.joint_trajectory.joint_names),
                        position=list(pts[k].positions), velocity=list(pts[k].velocities),
                        effort=list(pts[k].effort))
        tf = motion.base_trajectory.points[k].transforms[0]
        ps = PoseStamped()
        ps.header.frame_id = self.frame_id
        if now is not None:
            js.header.stamp = ps.header.stamp = now
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (
            tf.translation.x, tf.translation.y, tf.translation.z)
        ps.pose.orientation = tf.rotation
        return js, ps

    def _tick(self) -> None:
        with self._lock:
            motion = self._playback
            if motion is None:
                return
            pts = motion.joint_trajectory.points
            if self._cursor >= len(pts):
                self._timer.cancel()
                self._playback = None
                return
            k = self._cursor
            self._cursor += 1
        now = self.get_clock().now().to_msg()
        js, ps = self._states(motion, k, now)
        self.state_pub.publish(js)
        self.pose_pub.publish(ps)
        if self.tf_pub is not None:
            self.publish_tf(*self._sample(motion, k), now)


GEOMETRY_COLOURS = {'arm': (0.2, 0.6, 1.0, 0.5), 'spacecraft': (0.8, 0.8, 0.8, 0.4),
                    'payload': (1.0, 0.6, 0.0, 0.5), 'obstacle': (0.6, 0.3, 0.9, 0.4)}


def geometry_marker_shapes(shape: Any) -> list[tuple[int, tuple[float, float, float], Any]]:
    """RViz primitives of a collision shape: (marker type, scale, pose offset in the shape).

    A capsule is a cylinder and two spheres; a mesh its file (MESH_RESOURCE).
    """
    eye = pin.SE3.Identity()
    if shape.kind == 'box':
        return [(Marker.CUBE, tuple(shape.size), eye)]
    if shape.kind == 'sphere':
        d = 2.0 * shape.size[0]
        return [(Marker.SPHERE, (d, d, d), eye)]
    if shape.kind in ('cylinder', 'capsule'):
        r, length = shape.size
        out = [(Marker.CYLINDER, (2 * r, 2 * r, length), eye)]
        if shape.kind == 'capsule':
            out += [(Marker.SPHERE, (2 * r, 2 * r, 2 * r),
                     pin.SE3(np.eye(3), np.array([0.0, 0.0, s * 0.5 * length])))
                    for s in (-1.0, 1.0)]
        return out
    return [(Marker.MESH_RESOURCE, tuple(shape.scale), eye)]


def _valid_rate(value: Any) -> str:
    """'' when ``value`` is a usable playback rate, else why not."""
    try:
        rate = float(value)
    except (TypeError, ValueError):
        return f'expected a number, got {value!r}'
    return '' if math.isfinite(rate) and 0.0 <= rate <= 1000.0 else (
        f'must be in [0, 1000] (0 off, 1 real time), got {rate}')


def main(args: list[str] | None = None) -> None:
    """Run the planner node."""
    spin(PlannerNode, 2, args)


if __name__ == '__main__':
    main()
