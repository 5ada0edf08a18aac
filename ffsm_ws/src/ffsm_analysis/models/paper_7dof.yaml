# 7-DOF free-floating space manipulator of the paper, Section 5.1, Tables 1 and 2.
#
# Conventions (checked against the paper's own configurations A and B, see README):
# - Kinematics: STANDARD (distal) DH, T_i = Rz(theta_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
#   Table 1's header reads a_{i-1}/alpha_{i-1} (modified DH), but only the standard product puts
#   both configurations A and B at x_e_ini (residual ~1e-3 m, the rounding of the printed angles);
#   the modified-DH reading misses by more than 10 m.
# - The end-effector frame Sigma_E is the last DH frame T_7 (no extra tool offset).
# - Link inertial data (Table 2) are expressed in the link's JOINT frame F_i = T_{i-1} Rz(theta_i +
#   theta_offset_i): origin on joint i's axis, z along it, x along the link's common normal. This is
#   the reading that puts the 5.8 m booms' centres of mass at their mid-points (link 3: x = 2.9 m)
#   and link 6/7's at half their lengths (0.265 = d6/2, 0.6 = d7/2); in the distal DH frame they
#   would lie outside the links.
# - Inertia tensors are about the link's centre of mass, axes of its frame; ixy/iyz/izx are the
#   off-diagonal ENTRIES of the tensor (as in URDF), so link 4's Izx = -4 is I[0, 2] = I[2, 0] = -4.
# - Degrees only in keys that say so (*_deg); everything else SI.
name: paper_7dof
dh_convention: standard
inertial_frame: joint
base:
  mass: 7.5e4
  com: [0.0, 0.0, 0.0]
  inertia: {ixx: 7.5e4, iyy: 7.5e4, izz: 7.5e4, ixy: 0.0, iyz: 0.0, izx: 0.0}
mount:                       # pose of joint 1's frame (T_0) in the base frame
  xyz: [-0.2, 0.0, 2.0]
  rpy_deg: [0.0, 0.0, 0.0]
end_effector:                # Sigma_E relative to the last DH frame T_n
  xyz: [0.0, 0.0, 0.0]
  rpy_deg: [0.0, 0.0, 0.0]
joints:
  - name: joint1
    dh: {d: 1.2, a: 0.0, alpha_deg: 90.0, theta_offset_deg: 0.0}
    limits: {lower_deg: -180.0, upper_deg: 180.0, velocity_deg_s: 1.0, effort: 500.0}
    link: {mass: 30.0, com: [0.0, -0.265, 0.0],
           inertia: {ixx: 0.98, iyy: 0.57, izz: 0.98, ixy: 0.0, iyz: 0.0, izx: 0.0}}
  - name: joint2
    dh: {d: 0.53, a: 0.0, alpha_deg: -90.0, theta_offset_deg: 90.0}
    limits: {lower_deg: -180.0, upper_deg: 180.0, velocity_deg_s: 1.0, effort: 500.0}
    link: {mass: 30.0, com: [-0.265, 0.0, 0.0],
           inertia: {ixx: 0.57, iyy: 0.98, izz: 0.98, ixy: 0.0, iyz: 0.0, izx: 0.0}}
  - name: joint3
    dh: {d: 0.0, a: 5.8, alpha_deg: 0.0, theta_offset_deg: 0.0}
    limits: {lower_deg: -180.0, upper_deg: 180.0, velocity_deg_s: 1.0, effort: 500.0}
    link: {mass: 70.0, com: [2.9, 0.0, 0.0],
           inertia: {ixx: 1.32, iyy: 197.2, izz: 197.2, ixy: 0.0, iyz: 0.0, izx: 0.0}}
  - name: joint4
    dh: {d: 1.58, a: 5.8, alpha_deg: 0.0, theta_offset_deg: 0.0}   # d = d3 + d4 + d5
    limits: {lower_deg: -180.0, upper_deg: 180.0, velocity_deg_s: 1.0, effort: 500.0}
    link: {mass: 75.0, com: [2.7, 0.0, 0.5],
           inertia: {ixx: 1.91, iyy: 243.4, izz: 242.9, ixy: 0.0, iyz: 0.0, izx: -4.0}}
  - name: joint5
    dh: {d: 0.0, a: 0.0, alpha_deg: 90.0, theta_offset_deg: 0.0}
    limits: {lower_deg: -180.0, upper_deg: 180.0, velocity_deg_s: 1.0, effort: 500.0}
    link: {mass: 30.0, com: [0.0, 0.0, 0.265],
           inertia: {ixx: 0.98, iyy: 0.98, izz: 0.57, ixy: 0.0, iyz: 0.0, izx: 0.0}}
  - name: joint6
    dh: {d: 0.53, a: 0.0, alpha_deg: -90.0, theta_offset_deg: -90.0}
    limits: {lower_deg: -180.0, upper_deg: 180.0, velocity_deg_s: 1.0, effort: 500.0}
    link: {mass: 30.0, com: [0.0, 0.0, 0.265],
           inertia: {ixx: 0.98, iyy: 0.98, izz: 0.57, ixy: 0.0, iyz: 0.0, izx: 0.0}}
  - name: joint7
    dh: {d: 1.2, a: 0.0, alpha_deg: 0.0, theta_offset_deg: 0.0}
    limits: {lower_deg: -180.0, upper_deg: 180.0, velocity_deg_s: 1.0, effort: 500.0}
    link: {mass: 40.0, com: [0.0, 0.0, 0.6],
           inertia: {ixx: 5.18, iyy: 5.18, izz: 0.75, ixy: 0.0, iyz: 0.0, izx: 0.0}}
