# Clearly labelled VARIANT of the paper's case study: ONE parameter changed.
# The base inertia is 100x the printed 7.5e4 kg m^2 (7.5e6 kg m^2 about each axis, the order of
# a large space-station module); everything else is config/paper.yaml.  Reason: with the printed
# value, the payload's prescribed motion forces > 5 deg of base attitude for any lambda > ~0.006
# (momentum conservation), so the printed case is degenerate.  On this variant the capacity is
# non-trivial and the paper's phenomena (torque- versus attitude-bound, configuration dependence)
# appear.
scenario: variant_base_inertia
inherit: paper.yaml
description: Paper Section 5 with the base inertia scaled by 100 (7.5e6 kg m^2).
model:
  file: paper_7dof.yaml
  base_inertia_scale: 100.0
