# Waypoint task on the base-inertia variant: the end effector goes from x_e_ini through a
# via point above the straight line to x_e_des (issue #10; README "Tasks, constraints and
# redundancy resolution"). Poses as the paper's vectors [x, y, z, phi_1, phi_2, phi_3]
# (m, rad, R = Rz Ry Rx); times in s from the start; velocities optional (all or none).
inherit: variant_base_inertia.yaml
scenario: variant_waypoints
description: >
  variant_base_inertia with a three-waypoint end-effector trajectory (cubic Hermite on SE(3),
  at rest at both ends) instead of the straight line.
task:
  ee_trajectory:
    - {time: 0.0, pose: [-4.55, -6.7, 7.85, 1.5, 0.0, -3.0]}
    - {time: 40.0, pose: [-3.0, -7.6, 6.3, 1.55, -0.25, -3.0]}
    - {time: 80.0, pose: [-2.0, -7.5, 4.0, 1.6, -0.5, -3.0]}
