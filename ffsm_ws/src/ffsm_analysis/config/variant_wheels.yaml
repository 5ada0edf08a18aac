# The labelled VARIANT (config/variant_base_inertia.yaml: the paper's case with the base inertia
# x100, 7.5e6 kg m^2, a space-station-class base) whose attitude is HELD by a momentum-exchange
# array instead of floating freely (issue #22; README "Attitude control by wheels").
# Angles in radians unless the key ends in _deg; everything else SI.
#
# Device: a control-moment-gyro array sized like the International Space Station's (a base of
# this inertia is station-class; reaction wheels of a large servicer, ~100 N m s, are far too
# small for a 30 t payload, README table): 4 double-gimbal CMGs of 4760 N m s (3500 ft lbf s)
# stored momentum and ~258 N m (190 ft lbf) output torque each, the figures NASA gives for the
# ISS CMGs. A double-gimbal CMG can point its momentum in any direction, so the array's momentum
# envelope is a sphere of radius 4 x 4760 = 19040 N m s; the per-axis limits below are the
# largest cube inside it (every combination within them is reachable): 19040 / sqrt(3) =
# 10993 N m s, and likewise 4 x 258 / sqrt(3) = 596 N m of torque per axis (an upper bound: a
# CMG's torque also depends on its gimbal rates and on the array's geometry).
scenario: variant_wheels
inherit: variant_base_inertia.yaml
description: >-
  Paper Section 5 with the base inertia x100 (the variant), the base attitude held by an
  ISS-class CMG array (10993 N m s, 596 N m per axis).
task:
  base_control: attitude_hold     # free_floating | attitude_hold | wheel_controller
  # wheel_controller only: PD gains (N m/rad, N m s/rad) and the device's saturation per axis.
  # Here: natural frequency 0.3 rad/s, damping 1, on the 7.5e6 kg m^2 base (kp = I w^2,
  # kd = 2 zeta w I); the saturation is the array's (a controller saturates, the base rotates).
  attitude_kp: 6.75e5
  attitude_kd: 4.5e6
  wheel_torque_saturation: [596.0, 596.0, 596.0]
  wheel_momentum_saturation: [10993.0, 10993.0, 10993.0]
limits:
  wheel_momentum_max: [10993.0, 10993.0, 10993.0]   # N m s per base axis (see above)
  wheel_torque_max: [596.0, 596.0, 596.0]           # N m per base axis
