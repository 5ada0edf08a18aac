# Particle swarm optimisation over the IK seed q_r (initial configurations).
# Zero / empty => node's configured default.

uint32 particles           # swarm size
uint32 generations         # number of generations
float64 c1                 # cognitive acceleration coefficient
float64 c2                 # social acceleration coefficient
float64 inertia_weight     # inertia weight w
float64 velocity_clamp     # maximum particle velocity as a fraction of the range
uint64 seed                # random seed; 0 => node default
bool minimize              # contrast run: minimize lambda_max (paper's configuration B)
float64[] q_r_min          # lower bounds of q_r [rad]; empty => joint limits
float64[] q_r_max          # upper bounds of q_r [rad]; empty => joint limits
uint32 workers             # parallel worker processes; 0 => all cores; at most node parameter max_workers
# Must be EMPTY. A request may not name a Dask scheduler (a client unpickles what the
# cluster sends): the operator sets the node parameter dask_scheduler_address instead.
# Non-empty => INVALID_REQUEST.
string scheduler_address
