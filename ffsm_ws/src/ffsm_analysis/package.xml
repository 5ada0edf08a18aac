<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ffsm_analysis</name>
  <version>0.1.0</version>
  <description>Maximum load-carrying capacity (MLCC) analysis service for redundant free-floating space manipulators.</description>
  <maintainer email="ffsm@example.com">ffsm maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>ffsm_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>diagnostic_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>
  <depend>tf2_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>visualization_msgs</depend>

  <!-- The compiled motion kernel (optional at run time: ffsm_analysis/motion/kernel.py falls back to
       the Python loop and says why when it is not built). -->
  <exec_depend>ffsm_kernel</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- rviz2 (launch argument rviz:=true) is optional and not listed: it would pull a GUI stack
       into headless installs such as the Docker image; install ros-jazzy-rviz2 to use it. -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- ffsm_mount expands arm .xacro files (ros-jazzy-xacro; pip: xacro) -->
  <exec_depend>xacro</exec_depend>
  <!-- capacity atlas: tqdm (ffsm_atlas progress bar) has a rosdep key. -->
  <exec_depend>python3-tqdm</exec_depend>
  <!-- rosbags (MCAP recording, planner record_bag), cma (CMA-ES, optimize_trajectory), toppra
       (time-optimal timing, time_optimal.py) and pyarrow (atlas Parquet store) are on PyPI only,
       with no rosdep key: pip (requirements.txt; docker/Dockerfile installs them). -->
  <!-- Dask (PSO workers, optional) has no rosdep key in rosdistro: install it with
       pip or apt (python3-dask python3-distributed); see docker/Dockerfile.  threadpoolctl (one
       BLAS thread per PSO evaluation; without it only the speed differs) likewise: pip or apt
       python3-threadpoolctl. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-mypy</test_depend>      <!-- test_lint.py::test_mypy (else skipped) -->
  <!-- The documentation site (mkdocs.yml; make docs, test/test_docs.py) needs mkdocs and
       mkdocstrings-python from pip (requirements.txt); without them test_docs skips, saying so. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
