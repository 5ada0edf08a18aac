# Margins of one active constraint family (ConstraintMargins.families).

string name          # family name (BindingConstraint.kind_name), e.g. 'joint_torque'
uint8 kind           # its BindingConstraint KIND_* code
float64 margin       # minimum over its joints/axes with a finite limit of (limit - peak) [SI];
                     # no finite limit => 1.7976931348623157e308; negative => violated
float64[] margins    # per joint/axis (limit - peak) [SI]; no limit => 1.7976931348623157e308
