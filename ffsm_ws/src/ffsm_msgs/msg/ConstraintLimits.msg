# Feasibility limits of the motion. Joint arrays are in TaskDefinition.joint_names
# order. SI units, radians. Empty arrays / all-zero fixed arrays => node default.

float64[] q_min              # joint angle lower limits [rad]
float64[] q_max              # joint angle upper limits [rad]
float64[] qdot_max           # absolute joint rate limits [rad/s]
float64[] tau_min            # joint torque lower limits [N m]
float64[] tau_max            # joint torque upper limits [N m]
float64[3] base_attitude_max # absolute base attitude limit per Euler axis [rad]

# Boundary tolerances of Eq. 21 (a value within tolerance of a limit counts as
# binding at the boundary). Empty / all zero => node default.
float64[] tol_q                # [rad]
float64[] tol_qdot             # [rad/s]
float64[] tol_tau              # [N m]
float64[3] tol_base_attitude   # [rad]

# Optional constraints beyond the paper; 0 => node default (off unless the scenario sets one).
float64 base_rate_max             # |w_b|, magnitude of the base angular velocity [rad/s]
float64 ee_position_error_max     # end-effector position deviation from the path [m]
float64 ee_orientation_error_max  # end-effector orientation deviation from the path [rad]
# Their Eq. 21 tolerances; 0 => node default (1 % of the limit).
float64 tol_base_rate             # [rad/s]
float64 tol_ee_position           # [m]
float64 tol_ee_orientation        # [rad]
# Base attitude control by wheels or CMGs (TaskDefinition.base_control), per base-frame axis
# x, y, z: 3 values or empty (off; 0 values are refused). Eq. 21 tolerance: 1 % of the limit.
float64[] wheel_momentum_max      # |h_w,i|, momentum stored in the wheel array [N m s]
float64[] wheel_torque_max        # |dh_w,i/dt|, the array's torque [N m]
# Any registered constraint family's limit fields by name (FamilyLimit.name: a field name as
# above, or one of a family without named fields here). At most one entry per field; a field
# also set through its named field above, an unknown name or a wrong size => INVALID_REQUEST.
FamilyLimit[] family_limits
