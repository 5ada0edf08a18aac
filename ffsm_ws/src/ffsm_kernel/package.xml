<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ffsm_kernel</name>
  <version>0.1.0</version>
  <description>Compiled motion kernel (Pinocchio C++ API) of the ffsm_analysis tracking loop.</description>
  <maintainer email="ffsm@example.com">ffsm maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>ament_cmake_python</buildtool_depend>

  <build_depend>pybind11-dev</build_depend>
  <build_depend>eigen</build_depend>
  <build_depend>boost</build_depend>
  <build_depend>python3-dev</build_depend>
  <depend>pinocchio</depend>
  <depend>python3</depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
