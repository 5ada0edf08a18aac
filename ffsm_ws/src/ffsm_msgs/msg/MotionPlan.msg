# Sampled motion of the free-floating system. Empty when not requested.

# Manipulator joints: positions [rad], velocities [rad/s], accelerations [rad/s^2],
# effort [N m]; time_from_start [s].
trajectory_msgs/JointTrajectory joint_trajectory

# Base motion: joint_names ['base']; transforms of the base frame in the inertial
# frame [m, unit quaternion]; velocities [m/s, rad/s].
trajectory_msgs/MultiDOFJointTrajectory base_trajectory

float64[] ee_position_error      # end-effector position error per sample [m]
float64[] ee_orientation_error   # end-effector orientation error per sample [rad]
float64[] base_attitude_euler    # base attitude Euler angles [rad], s x 3 row-major
# Momentum stored in the base's wheels / CMGs (TaskDefinition.base_control), base-frame axes,
# s x 3 row-major [N m s], and their torque dh_w/dt [N m]; empty for a free-floating base.
float64[] wheel_momentum
float64[] wheel_torque
# What the motion is: complete => it covers the whole task (t0 .. t_f); false => it stops at
# the first violated constraint (a search run that exited early). feasible => every
# constraint holds along it. Margins and peaks in the enclosing result cover this motion only.
bool complete
bool feasible
