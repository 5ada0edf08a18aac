# Nominal payload rigidly attached to the last link; the carried payload is
# lambda * nominal (lambda in [0, 1] is the payload coefficient).
# SI units, REP 103 frames. Zero / empty values => node's configured default.

# Nominal payload mass m_load [kg]. Zero => node default.
float64 nominal_mass

# Principal moments of inertia I_load about the payload CoM, along its principal
# axes [kg m^2]. All zero => node default.
geometry_msgs/Vector3 principal_inertia

# Frame that com and orientation are given in: a frame of the model rigidly attached to the last
# link (the last link itself, the end effector, a tool frame; DescribeRobot lists the frames).
# Empty => the scenario's payload frame (each shipped scenario states it: payload.frame).
# The node transforms com and orientation into the last link frame for the fused body (Eq. 5);
# results echo the frame in payload_frame.
string frame

# Payload CoM position p_load in that frame [m]. All zero => the scenario's payload CoM (the
# same point, expressed in that frame).
geometry_msgs/Point com

# Orientation of the payload principal axes in that frame (unit quaternion).
# All-zero quaternion => identity (axes of that frame).
geometry_msgs/Quaternion orientation

# Polynomial coefficients of the inertia scaling c(lambda) per principal axis
# (Eq. 14), ascending powers starting at lambda^0 [dimensionless].
# Empty => node default.
float64[] coeff_x
float64[] coeff_y
float64[] coeff_z

# Collision shape of the payload (issue #30), in the payload frame (origin at com, axes of
# orientation); it stays while lambda scales mass and inertia.  Empty shape_type => the
# scenario's payload.shape (none if it has none); 'none' => no payload geometry.
string shape_type                  # '', 'none', 'box', 'cylinder', 'capsule' or 'sphere'
float64[<=3] shape_size            # box: x, y, z edges; cylinder/capsule: radius, length; sphere: radius [m]
geometry_msgs/Pose shape_pose      # the shape in the payload frame [m, unit quaternion; all-zero => identity]
