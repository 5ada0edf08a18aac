# One limit field of a registered constraint family, by its name (the generic way for the
# limits of any family to travel; the named ConstraintLimits fields stay for the shipped ones).

string name         # limit field name, e.g. 'base_rate_max', 'tol_base_rate', 'qdot_max'
float64[] values    # SI units, radians; as many as the field takes (1, 3 or one per joint)
