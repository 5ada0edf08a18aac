<?xml version="1.0"?>
<!-- A small free-flying servicer (480 kg) with a 6-joint arm; continuous pan and wrist joints. -->
<robot name="smallsat_6dof">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="480"/>
      <inertia ixx="95" ixy="0" ixz="0" iyy="110" iyz="0" izz="80"/>
    </inertial>
  </link>
  <joint name="shoulder_pan" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.45000000000000001 0 0.55000000000000004" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit velocity="0.10000000000000001" effort="60"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.10000000000000001" rpy="0 -0 0"/>
      <mass value="9"/>
      <inertia ixx="0.080000000000000002" ixy="0" ixz="0" iyy="0.080000000000000002" iyz="0" izz="0.050000000000000003"/>
    </inertial>
  </link>
  <joint name="shoulder_lift" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.25" rpy="1.5707963267948966 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="0.10000000000000001" effort="60"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.45000000000000001 0 0.050000000000000003" rpy="0 -0 0"/>
      <mass value="12"/>
      <inertia ixx="0.050000000000000044" ixy="0" ixz="0" iyy="0.84999999999999998" iyz="0" izz="0.84999999999999998"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.90000000000000002 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="0.10000000000000001" effort="40"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.40000000000000002 0 0.029999999999999999" rpy="0 -0 0"/>
      <mass value="9"/>
      <inertia ixx="0.03999999999999998" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.5"/>
    </inertial>
  </link>
  <joint name="wrist_1" type="continuous">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.80000000000000004 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit velocity="0.14999999999999999" effort="20"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="3"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.0080000000000000002"/>
    </inertial>
  </link>
  <joint name="wrist_2" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.14000000000000001" rpy="1.5707963267948966 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="0.14999999999999999" effort="20"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="3"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.0080000000000000002"/>
    </inertial>
  </link>
  <joint name="wrist_3" type="continuous">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.12" rpy="-1.5707963267948966 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit velocity="0.14999999999999999" effort="20"/>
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
    <child link="gripper_tcp"/>
    <origin xyz="0 0 0.10000000000000001" rpy="0 -0 0"/>
  </joint>
  <link name="gripper_tcp"/>
</robot>
