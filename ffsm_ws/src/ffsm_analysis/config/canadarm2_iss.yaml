# Canadarm2 (SSRMS) on a free-floating International Space Station: the showcase of mounting an
# arm on a spacecraft as data (README, "Canadarm2 on the ISS: capacity card").
# Angles in radians unless the key ends in _deg; everything else SI.
#
# Arm: models/SSRMS_Canadarm2.urdf, space-ros/simulation's URDF UNMODIFIED (md5
# 2006bbb44beca0fbb61144e8b0f6b2f1, Apache-2.0; models/README.md). Its own limits apply (no
# joint limit is set below): 2332 N m, 0.0698132 rad/s (4 deg/s), +-4.71239 rad (+-270 deg) for
# all 7 joints. Its massless `world` root and fixed `world_joint` are replaced by the mount
# (mounting.py); the 243.66 kg Base_SSRMS stays part of the arm (1505.32 kg in all).
#
# Station (model.spacecraft), a free-floating rigid body:
# - mass 418 190 kg: the ISS, Guinness World Records 2021 ("heaviest space station").
# - principal inertia about its CoM: an ESTIMATE (no published ISS inertia tensor was found with
#   the project's search tool), of the order the shared notes give (1e7-1e8 kg m^2). Two uniform
#   slender rods crossing at the CoM: the integrated truss with its arrays, ~125 t (~30 %) over
#   109 m along y, and the pressurized modules, ~293 t over 73 m along x:
#     Ixx = 125e3 * 109^2 / 12 = 1.24e8, Iyy = 293e3 * 73^2 / 12 = 1.30e8,
#     Izz = Ixx + Iyy = 2.54e8 kg m^2 (a planar body: the triangle inequality holds with
#     equality). The attitude-bound capacities below scale about linearly with it.
# - frame: x along the modules (flight direction), y along the truss (starboard), z up (zenith),
#   origin at the CoM.
# - mount: the arm's root frame (the URDF's `world`, 2 m below Base_SSRMS) at [0, 5, 4] m with
#   the station's axes: an ASSUMED position of the Mobile Base System on the central truss,
#   5 m starboard and 4 m above the CoM, the arm working above the station.
scenario: canadarm2_iss
description: >-
  Canadarm2 (space-ros URDF, unmodified, its own limits) mounted on a free-floating 418 t ISS
  (estimated inertia); default task: a 1 m translation of the end effector in 60 s.
model:
  file: SSRMS_Canadarm2.urdf          # from the package's models/ folder
  end_effector_frame: EE_SSRMS        # the Latching End Effector (the tip link)
  spacecraft:
    mass: 418190.0
    com: [0.0, 0.0, 0.0]
    inertia: [1.24e8, 1.30e8, 2.54e8]
    mount_xyz: [0.0, 5.0, 4.0]
    mount_rpy_deg: [0.0, 0.0, 0.0]
task:
  # Poses [x, y, z, phi_1, phi_2, phi_3] (m, rad) in the inertial frame (= the station frame at
  # t = 0), R = Rz(phi_1) Ry(phi_2) Rx(phi_3). ee_pose_ini is the end effector at A (and B);
  # ee_pose_des the same orientation 1 m along -x (toward the station's aft): a final approach.
  ee_pose_ini: [12.632309, 5.765106, 9.483898, 0.093268, -0.498796, -2.166055]
  ee_pose_des: [11.632309, 5.765106, 9.483898, 0.093268, -0.498796, -2.166055]
  base_pose_ini: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  total_time: 60.0
  accel_time: 15.0
  decel_time: 15.0
  control_period: 0.1
  tracking_mode: 1
  feedback_gain: 0.0
  default_configuration: A
named_configurations_deg:
  # Both put the end effector at ee_pose_ini (IK residual < 1e-5 m): two postures of the arm.
  # At A the payload CoM is 13.5 m from the Shoulder_Yaw joint, sigma_min(J*) = 1.0.
  A: [35.0, -40.0, -65.0, -120.0, -145.0, -90.0, -5.0]
  B: [16.3015, -214.1726, -16.9809, -107.6076, 30.5251, -91.1788, -197.5828]
payload:
  # A cylinder 4.4 m in diameter and 10 m long (the size of a cargo vehicle) grappled at one end:
  # CoM 5.5 m from the end-effector frame along its -z (0.5 m of end effector + half the
  # length), axis along that z. 1000 t nominal so that lambda stays <= 1 on the capacity card;
  # the inertia scales with the mass (c(lambda) = lambda): I = m [9.543, 9.543, 2.42] m^2.
  nominal_mass: 1.0e6
  principal_inertia: [9.543e6, 9.543e6, 2.42e6]
  com: [0.0, 0.0, -5.5]              # in the frame of the last joint (Wrist_Roll = EE_SSRMS)
  orientation_rpy: [0.0, 0.0, 0.0]
  coefficients:
    x: [0.0, 1.0]
    y: [0.0, 1.0]
    z: [0.0, 1.0]
limits:
  # Joint limits: none here, the URDF's apply (see above). The station's attitude limit is not
  # in a URDF: 5 deg about each axis, as in the paper.
  base_attitude_max_deg: [5.0, 5.0, 5.0]
  tol_q_deg: 1.0                     # Eq. 21 tolerances, ~1 % of the limits
  tol_qdot_deg_s: 0.04
  tol_tau: 23.0
  tol_base_attitude_deg: [0.05, 0.05, 0.05]
search:
  initial_step: 0.02
  max_refinements: 15
  lambda_upper: 1.0
ik:
  tolerance: 1.0e-4
  max_iterations: 100
pso:
  particles: 20
  generations: 10
  c1: 2.0
  c2: 2.0
  inertia_weight: [0.9, 0.4]
  velocity_clamp: 0.2
  seed: 1
# Collision geometry (issue #30): the URDF's <collision> elements reference meshes of the
# authors' machine (file:///home/spaceros-user/...) that are not shipped, so every link gets its
# capsule along the chain instead (stated in the log). The station body is an ESTIMATE like its
# inertia: the pressurized modules as a 4.2 m x 73 m cylinder along x and the integrated truss as
# a 109 m x 5 m x 3 m box along y, both through the CoM; the mount at z = 4 m sits above both.
# Off unless a request (or a scenario) sets limits clearance_min.
geometry:
  missing_mesh: capsule
  spacecraft:
    - {cylinder: [2.1, 73.0], rpy_deg: [0.0, 90.0, 0.0]}
    - {box: [5.0, 109.0, 3.0]}
