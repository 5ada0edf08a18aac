# Task of the free-floating space manipulator for one load-carrying capacity analysis.
#
# Conventions: SI units, angles in radians, frames per REP 103 (x forward, y left,
# z up, right-handed). Poses are expressed in the inertial frame. Any empty array,
# empty string or zero duration means "use the node's configured default".

# Tracking modes (paper Sec. 3).
uint8 MODE_DEFAULT=0                         # use the node's configured default mode
uint8 MODE_POSE=1                            # type 1: continuous end-effector pose tracking
uint8 MODE_POSITION_FIXED_BASE_ATTITUDE=2    # type 2: position tracking, zero base attitude disturbance
uint8 MODE_POSITION_BASE_ATTITUDE_PROFILE=3  # type 3: position tracking, base attitude follows a profile

# Joint names of the manipulator. Empty => model joint order; otherwise it must
# equal the model's joint names (same order is used for every joint array below).
string[] joint_names

# Named initial configuration from the node config (e.g. 'A' or 'B').
# Used only when q_ini is empty. Empty => node default.
string named_configuration

# Initial joint configuration q_ini [rad]. Empty => named_configuration, or, when
# that is empty too and ee_pose_ini is given, inverse kinematics from q_seed.
float64[] q_ini

# IK seed configuration q_r of Eq. 22 [rad]. Empty => node default seed.
float64[] q_seed

# Base frame pose in the inertial frame at t0 [m, unit quaternion]. Empty => node default.
geometry_msgs/Pose[<=1] base_pose_ini

# Initial end-effector pose x_e_ini in the inertial frame [m, unit quaternion];
# target of the IK when q_ini is empty. Empty => forward kinematics of q_ini.
geometry_msgs/Pose[<=1] ee_pose_ini

# Desired final end-effector pose x_e_des in the inertial frame [m, unit quaternion].
# Empty => node default.
geometry_msgs/Pose[<=1] ee_pose_des

# Goal relative to the start pose instead: a displacement in the inertial frame applied to the
# end-effector pose at t0 (p_0, R_0): goal position = p_0 + position, goal rotation =
# orientation * R_0 (a rotation about inertial axes through the end effector) [m, unit
# quaternion]. "Move 1 m along x" is {position: {x: 1.0}}. Exclusive with ee_pose_des and
# ee_trajectory. Empty => ee_pose_des.
geometry_msgs/Pose[<=1] ee_displacement

# Trapezoidal timing profile [s]. Zero => node default.
builtin_interfaces/Duration total_time      # t_f - t0
builtin_interfaces/Duration accel_time      # acceleration phase duration
builtin_interfaces/Duration decel_time      # deceleration phase duration
builtin_interfaces/Duration control_period  # sampling / integration period

# One of the MODE_* constants. MODE_DEFAULT (0) => node default.
uint8 tracking_mode

# Mode 3 only: base attitude at t_f in the inertial frame (unit quaternion),
# interpolated from the initial base attitude with the same trapezoidal profile.
# Empty => node default.
geometry_msgs/Quaternion[<=1] base_attitude_final

# Modes 2 and 3 only: which end-effector quantity is tracked besides the base attitude
# ("position (or orientation) tracking", paper Sec. 3). TRACK_POSITION (0) is the default.
uint8 TRACK_POSITION=0
uint8 TRACK_ORIENTATION=1
uint8 tracked_quantity

# Initial momentum of the whole system [P (N s); L (N m s)]: linear momentum and angular
# momentum about the system centre of mass, inertial axes. Empty => zero (the paper's Eq. 2).
float64[] initial_momentum

# End-effector trajectory through waypoints, instead of the straight line to ee_pose_des.
# Empty points => the straight line with the trapezoidal timing above (the paper's task).
# joint_names: exactly one entry (the end effector, any name); per point transforms[0] = the
# end-effector pose in the inertial frame (header.frame_id empty or "inertial"), time_from_start
# strictly increasing (the motion's t0 is the first point), velocities[0] optional (all points or
# none; inertial [v; w], zero at both ends when absent), accelerations must be empty.
# Interpolated on SE(3) by cubic Hermite segments (continuous velocity). The first point must be
# the end-effector pose at t0 (q_ini, or the IK target: ee_pose_ini, else the first point itself).
# Exclusive with ee_pose_des, total_time, accel_time and decel_time.
trajectory_msgs/MultiDOFJointTrajectory ee_trajectory

# Redundancy resolution of Eq. 10. Empty => node default ("min_norm", the paper's A^+ b).
# "base_reaction" (minimize the base angular rate), "kinetic_energy" (minimize the system's
# kinetic energy), "joint_rate" (minimize joint rates over their limits): the minimum-norm
# solution plus the null-space self-motion minimizing that objective.
string redundancy_resolution
# Null-space gain k in [0, 1] of those schemes (1 = full minimization). 0 => node default (1).
float64 redundancy_gain

# Base attitude control (momentum-exchange devices: reaction wheels or CMGs; README "Attitude
# control by wheels"). Empty => node default ("free_floating", the paper). "attitude_hold": ideal
# wheels keep the base angular velocity zero (the base still translates); "wheel_controller": a
# PD law on the base attitude error, dh_w/dt = sat(kp e + kd w_b) per base axis, the base rotates
# when the wheels saturate. Modes 2 and 3 (base attitude prescribed) need "free_floating".
string base_control
float64 attitude_kp                   # wheel_controller: [N m/rad], >= 0, <= 1e15; 0 => node default
float64 attitude_kd                   # wheel_controller: [N m s/rad], >= 0, <= 1e15; 0 => node default
float64[] wheel_torque_saturation     # wheel_controller: per base axis [N m]; empty => node default
float64[] wheel_momentum_saturation   # wheel_controller: per base axis [N m s]; empty => node default
