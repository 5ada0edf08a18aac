# Canadarm2 on the ISS (config/canadarm2_iss.yaml, unchanged) with the station's attitude HELD by
# its control moment gyros, as the ISS does while the arm moves cargo (issue #22; README
# "Attitude control by wheels"). Angles in radians unless the key ends in _deg; everything SI.
#
# Device: the ISS CMG array, 4 double-gimbal CMGs of 4760 N m s (3500 ft lbf s) stored momentum
# and ~258 N m (190 ft lbf) output torque each, the figures NASA gives for the ISS CMGs (Boeing's
# ISS motion-control fact sheet gives 3600 ft lbf s = 4880 N m s per CMG: 2.5 % more; the lower
# figure is kept, the conservative one). A
# double-gimbal CMG can point its momentum in any direction: the array's envelope is a sphere of
# radius 4 x 4760 = 19040 N m s, and the per-axis limits below are the largest cube inside it,
# 19040 / sqrt(3) = 10993 N m s, and 4 x 258 / sqrt(3) = 596 N m of torque per axis (an upper
# bound: a CMG's torque also depends on its gimbal rates and the array geometry). The station's
# own disturbances (gravity gradient, drag) that the CMGs also absorb are not modelled.
scenario: canadarm2_iss_cmg
inherit: canadarm2_iss.yaml
description: >-
  Canadarm2 on the 418 t ISS (estimated inertia) with the attitude held by the ISS CMG array
  (10993 N m s, 596 N m per axis); default task: a 1 m translation of the end effector in 60 s.
task:
  base_control: attitude_hold
  # wheel_controller only: natural frequency 0.05 rad/s, damping 1, on ~1.3e8 kg m^2
  # (kp = I w^2, kd = 2 zeta w I); the saturation is the array's.
  attitude_kp: 3.25e5
  attitude_kd: 1.3e7
  wheel_torque_saturation: [596.0, 596.0, 596.0]
  wheel_momentum_saturation: [10993.0, 10993.0, 10993.0]
limits:
  wheel_momentum_max: [10993.0, 10993.0, 10993.0]   # N m s per station axis (see above)
  wheel_torque_max: [596.0, 596.0, 596.0]           # N m per station axis
