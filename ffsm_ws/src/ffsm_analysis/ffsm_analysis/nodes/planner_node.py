"""Planner node: tracking motion of a task and payload as ROS trajectories, with playback.

* ``/ffsm/plan_motion`` (``ffsm_msgs/srv/PlanMotion``): plans the motion at a payload coefficient;
* subscribes to ``/ffsm/mlcc_result`` and republishes the motion at lambda_max of each result;
* publishes ``/ffsm/joint_trajectory`` (``trajectory_msgs/JointTrajectory``) and
  ``/ffsm/base_trajectory`` (``trajectory_msgs/MultiDOFJointTrajectory``, base pose and twist in
  the inertial frame) as latched topics (reliable, transient local);
* optional playback (parameter ``playback_rate``: 0 off, 1 real time, 10 ten times faster) as
  ``/ffsm/joint_states`` (``sensor_msgs/JointState``) and ``/ffsm/base_pose``
  (``geometry_msgs/PoseStamped``).
"""

from __future__ import annotations

import threading
import traceback
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from ffsm_msgs.msg import MlccResult, MotionPlan
from ffsm_msgs.srv import PlanMotion

from ..config import load_scenario
from ..mlcc import check_feasibility
from ..tracking import TrajectoryTracker
from . import conversions as cv
from . import spin
from .analysis_node import LATCHED, declare_bounds, error_kind


class PlannerNode(Node):
    """Plans and publishes tracking motions."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault('namespace', 'ffsm')
        super().__init__('planner', **kwargs)
        self.declare_parameter('scenario', 'paper')
        self.declare_parameter('robot_description', '')
        self.declare_parameter('playback_rate', 0.0)
        self.declare_parameter('frame_id', 'inertial')
        self.scenario = load_scenario(self.get_parameter('scenario').value,
                                      self.get_parameter('robot_description').value)
        self.frame_id = str(self.get_parameter('frame_id').value)
        self.bounds = declare_bounds(self)
        group = MutuallyExclusiveCallbackGroup()
        self.joint_pub = self.create_publisher(JointTrajectory, 'joint_trajectory', LATCHED)
        self.base_pub = self.create_publisher(MultiDOFJointTrajectory, 'base_trajectory',
                                              LATCHED)
        self.state_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.pose_pub = self.create_publisher(PoseStamped, 'base_pose', 10)
        self.create_service(PlanMotion, 'plan_motion', self._plan, callback_group=group)
        self.create_subscription(MlccResult, 'mlcc_result', self._on_result, LATCHED,
                                 callback_group=group)
        self._lock = threading.Lock()
        self._playback: MotionPlan | None = None
        self._cursor = 0
        self._timer = None
        self.published = 0

    def _plan(self, request: PlanMotion.Request,
              response: PlanMotion.Response) -> PlanMotion.Response:
        sc = self.scenario
        try:
            task = cv.task_from_msg(request.task, sc, self.bounds)
            payload = cv.payload_from_msgs(request.payload, sc, self.bounds)
            lam = float(request.payload_lambda)
            if not (0.0 <= lam <= 1.0):
                raise cv.RequestError(f'payload_lambda: must be in [0, 1], got {lam}')
            res = check_feasibility(TrajectoryTracker(sc.system, task, sc.limits), payload, lam)
            response.motion = cv.motion_to_msg(res, sc.system.joint_names, self.frame_id)
            response.error_code = response.NONE
            if request.publish:
                self.publish_motion(response.motion)
        except Exception as exc:  # noqa: BLE001 - a request never takes the node down
            response.error_code = error_kind(exc)
            response.error_msg = str(exc)
            if response.error_code == response.INTERNAL_ERROR:
                self.get_logger().error(traceback.format_exc())
        return response

    def _on_result(self, msg: MlccResult) -> None:
        # Only whole motions go onto the latched trajectories; a prefix that ends at the first
        # violation is not a plan anyone should execute (it stays in the MlccResult, flagged).
        if msg.error_code == MlccResult.NONE and msg.motion.joint_trajectory.points:
            if msg.motion.complete:
                self.publish_motion(msg.motion)
            else:
                self.get_logger().warning('mlcc_result: motion incomplete, not republished')

    def publish_motion(self, motion: MotionPlan) -> None:
        """Publish the latched trajectories and (re)start the playback."""
        stamp = self.get_clock().now().to_msg()
        motion.joint_trajectory.header.stamp = stamp
        motion.joint_trajectory.header.frame_id = self.frame_id
        motion.base_trajectory.header.stamp = stamp
        motion.base_trajectory.header.frame_id = self.frame_id
        self.joint_pub.publish(motion.joint_trajectory)
        self.base_pub.publish(motion.base_trajectory)
        self.published += 1
        rate = float(self.get_parameter('playback_rate').value)
        pts = motion.joint_trajectory.points
        if rate > 0.0 and len(pts) > 1:
            dt = cv.duration_to_sec(pts[1].time_from_start) - cv.duration_to_sec(
                pts[0].time_from_start)
            with self._lock:
                self._playback, self._cursor = motion, 0
                if self._timer is not None:
                    self.destroy_timer(self._timer)
                self._timer = self.create_timer(max(dt / rate, 1e-3), self._tick)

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
        js = JointState(name=list(motion.joint_trajectory.joint_names),
                        position=list(pts[k].positions), velocity=list(pts[k].velocities),
                        effort=list(pts[k].effort))
        js.header.stamp = now
        self.state_pub.publish(js)
        tf = motion.base_trajectory.points[k].transforms[0]
        ps = PoseStamped()
        ps.header.stamp = now
        ps.header.frame_id = self.frame_id
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (
            tf.translation.x, tf.translation.y, tf.translation.z)
        ps.pose.orientation = tf.rotation
        self.pose_pub.publish(ps)


def main(args: list[str] | None = None) -> None:
    """Run the planner node."""
    spin(PlannerNode, 2, args)


if __name__ == '__main__':
    main()
