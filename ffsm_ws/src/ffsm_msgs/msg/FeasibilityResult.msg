# Feasibility of one payload.
# Note: 'lambda' is a Python keyword and is not supported by rosidl_generator_py,
# hence the name payload_lambda.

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

bool feasible                    # true => all constraints hold along the path
float64 payload_lambda           # payload coefficient that was checked [dimensionless]
float64 payload_mass             # payload_lambda * nominal_mass [kg]
string payload_frame             # frame the payload (PayloadSpec) was given in
BindingConstraint first_violation  # first violated constraint; kind NONE if feasible
ConstraintMargins margins        # margins along the path
float64 tau_max                  # peak absolute joint torque [N m]
float64 phi_b_max                # peak absolute base attitude deviation [rad]
float64[3] wheel_momentum_peak   # peak |h_w,i| per base axis x, y, z [N m s]; 0: free floating
MotionPlan motion                # empty when not requested
