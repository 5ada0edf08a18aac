# The constraint that limits the payload (or the first one violated).

uint8 KIND_NONE=0           # no constraint binds (MLCC: none up to lambda_upper)
uint8 KIND_JOINT_RATE=1     # |qdot_i| <= qdot_max_i
uint8 KIND_JOINT_ANGLE=2    # q_min_i <= q_i <= q_max_i
uint8 KIND_BASE_ATTITUDE=3  # |phi_b_k| <= base_attitude_max_k
uint8 KIND_JOINT_TORQUE=4   # tau_min_i <= tau_i <= tau_max_i
uint8 KIND_SINGULARITY=5    # dynamic singularity of the generalized Jacobian
uint8 KIND_BASE_RATE=6      # |w_b| <= base_rate_max (index 0)
uint8 KIND_EE_TRACKING_ERROR=7  # end-effector deviation: index 0 position [m], 1 orientation [rad]
uint8 KIND_WHEEL_MOMENTUM=8  # |h_w,i| <= wheel_momentum_max_i, base axes x, y, z (index 0..2) [N m s]
uint8 KIND_WHEEL_TORQUE=9    # |dh_w,i/dt| <= wheel_torque_max_i, base axes (index 0..2) [N m]
uint8 KIND_CLEARANCE=10      # signed distance of collision pair index >= clearance_min [m]; name: 'a | b'

uint8 kind          # one of KIND_*
string kind_name    # human-readable name of kind, e.g. 'joint_torque'
int32 index         # joint index (0-based), Euler axis 0..2, or as in KIND_*; -1 => none
string name         # joint name, Euler axis name, '|w_b|', 'position'/'orientation', collision pair 'a | b'; empty => none
float64 time        # time from the start of the motion [s]
float64 value       # value of the constrained quantity (SI: rad, rad/s, N m, m)
float64 limit       # limit it was compared with (SI: rad, rad/s, N m, m)
