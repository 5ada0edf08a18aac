<?xml version="1.0"?>
<!-- Generated from the DH description "paper_7dof" by ffsm_analysis.model.description. -->
<robot name="paper_7dof">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 -0 0"/>
      <mass value="75000"/>
      <inertia ixx="75000" ixy="0" ixz="0" iyy="75000" iyz="0" izz="75000"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="-0.20000000000000001 0 2" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" velocity="0.017453292519943295" effort="500"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.26500000000000001 0" rpy="0 -0 0"/>
      <mass value="30"/>
      <inertia ixx="0.97999999999999998" ixy="0" ixz="0" iyy="0.56999999999999995" iyz="0" izz="0.97999999999999998"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 1.2" rpy="0.78539816339744839 -1.5707963267948966 0.78539816339744828"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" velocity="0.017453292519943295" effort="500"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.26500000000000001 0 0" rpy="0 -0 0"/>
      <mass value="30"/>
      <inertia ixx="0.56999999999999995" ixy="0" ixz="0" iyy="0.97999999999999998" iyz="0" izz="0.97999999999999998"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.53000000000000003" rpy="-1.5707963267948966 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" velocity="0.017453292519943295" effort="500"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="2.8999999999999999 0 0" rpy="0 -0 0"/>
      <mass value="70"/>
      <inertia ixx="1.3199999999999932" ixy="0" ixz="0" iyy="197.19999999999999" iyz="0" izz="197.19999999999999"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="5.7999999999999998 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" velocity="0.017453292519943295" effort="500"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="2.7000000000000002 0 0.5" rpy="0 -0 0"/>
      <mass value="75"/>
      <inertia ixx="1.9099999999999966" ixy="0" ixz="-4" iyy="243.40000000000001" iyz="0" izz="242.90000000000001"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="5.7999999999999998 0 1.5800000000000001" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" velocity="0.017453292519943295" effort="500"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.26500000000000001" rpy="0 -0 0"/>
      <mass value="30"/>
      <inertia ixx="0.97999999999999998" ixy="0" ixz="0" iyy="0.97999999999999998" iyz="0" izz="0.56999999999999995"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="0.78539816339744828 1.5707963267948963 -0.78539816339744828"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" velocity="0.017453292519943295" effort="500"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.26500000000000001" rpy="0 -0 0"/>
      <mass value="30"/>
      <inertia ixx="0.97999999999999998" ixy="0" ixz="0" iyy="0.97999999999999998" iyz="0" izz="0.56999999999999995"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0.53000000000000003" rpy="-1.5707963267948966 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" velocity="0.017453292519943295" effort="500"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.59999999999999998" rpy="0 -0 0"/>
      <mass value="40"/>
      <inertia ixx="5.1799999999999997" ixy="0" ixz="0" iyy="5.1799999999999997" iyz="0" izz="0.75"/>
    </inertial>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link7"/>
    <child link="ee_link"/>
    <origin xyz="0 0 1.2" rpy="0 -0 0"/>
  </joint>
  <link name="ee_link"/>
</robot>
