# Maximum load-carrying capacity (MLCC) of one task.

# Error codes.
uint16 NONE=0
uint16 INVALID_REQUEST=1
uint16 IK_FAILED=2
uint16 BUSY=3
uint16 CANCELED=4
uint16 INTERNAL_ERROR=99

uint16 error_code        # one of the codes above; NONE => success
string error_msg         # human-readable reason; empty on success
string[] warnings         # about the model and so the answer (e.g. a free-floating base lighter
                          # than the arm); also logged by the node at start-up; empty = none

bool competent           # false => "incompetent": no lambda in [0, lambda_upper] is feasible
float64 lambda_max       # maximum feasible payload coefficient [dimensionless, 0..lambda_upper]
float64 lambda_upper     # the search's upper end (SearchSettings.lambda_upper; > 1: beyond nominal)
float64 payload_mass     # lambda_max * nominal_mass [kg]
string summary           # one line: lambda_max, mass, binding, next family, singularity

# Payload inertia at lambda_max about the payload CoM, expressed in the last link
# frame [kg, m, kg m^2].
geometry_msgs/Inertia payload_inertia
string payload_frame         # frame the payload (PayloadSpec) was given in

# Constraint that limits lambda_max: the family with the smallest family_limits entry (its
# worst sample at lambda_max); KIND_NONE when nothing binds up to lambda_upper; KIND_SINGULARITY
# when the run just above lambda_max passes J* below near_singular_threshold (value: sigma_min,
# limit: the threshold).
BindingConstraint binding
float64 tau_max              # peak absolute joint torque at lambda_max [N m]
float64 phi_b_max            # peak absolute base attitude deviation at lambda_max [rad]
float64[3] wheel_momentum_peak  # peak |h_w,i| per base axis x, y, z at lambda_max [N m s]; 0: free floating
ConstraintMargins margins    # margins at lambda_max
# Per constraint family: the coefficient at which it alone is first violated (capacity
# breakdown; evaluate_mlcc and the optimization's result).  Empty where not computed.
ConstraintCapacity[] family_limits
float64 min_singular_value       # smallest singular value of J* along the motion at lambda_max
float64 min_singular_value_time  # where it is smallest [s]
bool near_singular               # the motion at (or just above) lambda_max passes J* below the
                                 # node parameter near_singular_threshold
float64[] q_ini              # initial configuration that was used [rad]
MotionPlan motion            # motion at lambda_max; empty when not requested
uint32 evaluations           # number of motion evaluations used by the search
builtin_interfaces/Duration compute_time   # wall time of the computation [s]
