<?xml version="1.0"?>
<!-- Example of a third-party style floating-base URDF (for "Analyze your own robot"): joints Joint_1..6, placeholder limits 1e9, tip EE_Link next to a camera_link leaf, 1.6 t chaser base. -->
<robot name="chaser_6dof">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="1600"/>
      <inertia ixx="320" ixy="0" ixz="0" iyy="370" iyz="0" izz="270"/>
    </inertial>
  </link>
  <joint name="Joint_1" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.45000000000000001 0 0.55000000000000004" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit velocity="1e9" effort="1e9"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.10000000000000001" rpy="0 -0 0"/>
      <mass value="9"/>
      <inertia ixx="0.080000000000000002" ixy="0" ixz="0" iyy="0.080000000000000002" iyz="0" izz="0.050000000000000003"/>
    </inertial>
  </link>
  <joint name="Joint_2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.25" rpy="1.5707963267948966 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1e9" upper="1e9" velocity="1e9" effort="1e9"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.45000000000000001 0 0.050000000000000003" rpy="0 -0 0"/>
      <mass value="12"/>
      <inertia ixx="0.050000000000000044" ixy="0" ixz="0" iyy="0.84999999999999998" iyz="0" izz="0.84999999999999998"/>
    </inertial>
  </link>
  <joint name="Joint_3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.90000000000000002 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1e9" upper="1e9" velocity="1e9" effort="1e9"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.40000000000000002 0 0.029999999999999999" rpy="0 -0 0"/>
      <mass value="9"/>
      <inertia ixx="0.03999999999999998" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.5"/>
    </inertial>
  </link>
  <joint name="Joint_4" type="continuous">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.80000000000000004 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit velocity="1e9" effort="1e9"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="3"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.0080000000000000002"/>
    </inertial>
  </link>
  <joint name="Joint_5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.14000000000000001" rpy="1.5707963267948966 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1e9" upper="1e9" velocity="1e9" effort="1e9"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="3"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.0080000000000000002"/>
    </inertial>
  </link>
  <joint name="Joint_6" type="continuous">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.12" rpy="-1.5707963267948966 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit velocity="1e9" effort="1e9"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.029999999999999999" rpy="0 -0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0060000000000000001" ixy="0" ixz="0" iyy="0.0060000000000000001" iyz="0" izz="0.0050000000000000001"/>
    </inertial>
  </link>
  <joint name="tcp_mount" type="fixed">
    <parent link="link6"/>
    <child link="EE_Link"/>
    <origin xyz="0 0 0.10000000000000001" rpy="0 -0 0"/>
  </joint>
  <link name="EE_Link"/>
  <joint name="camera_mount" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0 0.5 0.5" rpy="0 0 0"/>
  </joint>
  <link name="camera_link"/>
</robot>
