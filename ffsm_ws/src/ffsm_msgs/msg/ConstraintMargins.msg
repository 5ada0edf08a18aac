# Minimum over the path of (limit - |value|) per constraint family, SI units;
# negative => violated. Zero-length arrays => not computed.
# A family margin is the minimum over the joints/axes that have a finite limit.
# A family with no finite limit at all (e.g. every joint continuous, no angle
# limit) reports 1.7976931348623157e308 (float64 max, Python sys.float_info.max):
# unbounded, never 0 (0 means "at the boundary"). No field is ever NaN or inf.

float64 joint_angle     # [rad]
float64 joint_rate      # [rad/s]
float64 joint_torque    # [N m]
float64 base_attitude   # [rad]
# Optional constraints (ConstraintLimits.base_rate_max, ee_*_error_max); off => the largest
# float64 (1.7976931348623157e308: no limit).
float64 base_rate           # [rad/s]
float64 ee_position_error   # [m]
float64 ee_orientation_error  # [rad]
float64 wheel_momentum      # [N m s] (ConstraintLimits.wheel_momentum_max)
float64 wheel_torque        # [N m] (ConstraintLimits.wheel_torque_max)

# Every active constraint family (checking order), by name: the generic form of the fields above
# (a family without a named field here appears only in this list).
FamilyMargin[] families

float64[] per_joint_torque_peak   # peak |tau_i| over the path per joint [N m]
float64[] per_joint_rate_peak     # peak |qdot_i| over the path per joint [rad/s]
