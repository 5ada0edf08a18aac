# Nominal payload rigidly attached to the last link; the carried payload is
# lambda * nominal (lambda in [0, 1] is the payload coefficient).
# SI units, REP 103 frames. Zero / empty values => node's configured default.

# Nominal payload mass m_load [kg]. Zero => node default.
float64 nominal_mass

# Principal moments of inertia I_load about the payload CoM, along its principal
# axes [kg m^2]. All zero => node default.
geometry_msgs/Vector3 principal_inertia

# Payload CoM position p_load in the last link frame [m].
geometry_msgs/Point com

# Orientation of the payload principal axes in the last link frame (unit quaternion).
# All-zero quaternion => identity.
geometry_msgs/Quaternion orientation

# Polynomial coefficients of the inertia scaling c(lambda) per principal axis
# (Eq. 14), ascending powers starting at lambda^0 [dimensionless].
# Empty => node default.
float64[] coeff_x
float64[] coeff_y
float64[] coeff_z
