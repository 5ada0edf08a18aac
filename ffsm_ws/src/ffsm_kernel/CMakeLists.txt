cmake_minimum_required(VERSION 3.16)
project(ffsm_kernel CXX)

# Compiled motion kernel of ffsm_analysis.motion.tracking (issue #13): one translation unit, linked
# against the Pinocchio that the Python side uses (the `pin` wheel's cmeel prefix in the venv,
# or a ROS install's ros-jazzy-pinocchio), so that the live pin.Model objects are shared.
find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

# The wheels' CMake prefixes: cmeel.prefix (pin, eigenpy, boost, cmeel-eigen) and pybind11.
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c
    "import sysconfig, os; p = os.path.join(sysconfig.get_paths()['purelib'], 'cmeel.prefix'); print(p if os.path.isdir(p) else '', end='')"
  OUTPUT_VARIABLE FFSM_CMEEL_PREFIX)
if(FFSM_CMEEL_PREFIX)
  list(PREPEND CMAKE_PREFIX_PATH "${FFSM_CMEEL_PREFIX}")
  message(STATUS "ffsm_kernel: using the pin wheel's prefix ${FFSM_CMEEL_PREFIX}")
endif()
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c "import pybind11; print(pybind11.get_cmake_dir(), end='')"
  OUTPUT_VARIABLE FFSM_PYBIND11_DIR ERROR_QUIET)
if(FFSM_PYBIND11_DIR)
  set(pybind11_DIR "${FFSM_PYBIND11_DIR}")
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG REQUIRED)

find_package(Eigen3 REQUIRED)
# The pin wheel's pinocchioConfig.cmake wants urdfdom_headers, coal, OpenMP ... that the wheels
# do not all ship; the kernel needs only the headers and libpinocchio_default, so with the wheel
# the target is declared here with the compile definitions of the wheel's pinocchioTargets.cmake.
if(FFSM_CMEEL_PREFIX AND EXISTS "${FFSM_CMEEL_PREFIX}/lib/libpinocchio_default.so")
  add_library(ffsm_pinocchio INTERFACE)
  target_include_directories(ffsm_pinocchio SYSTEM INTERFACE "${FFSM_CMEEL_PREFIX}/include")
  target_compile_definitions(ffsm_pinocchio INTERFACE
    BOOST_MPL_LIMIT_LIST_SIZE=30 BOOST_MPL_LIMIT_VECTOR_SIZE=30
    BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS BOOST_FUSION_INVOKE_MAX_ARITY=12
    PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION)
  target_link_libraries(ffsm_pinocchio INTERFACE
    "${FFSM_CMEEL_PREFIX}/lib/libpinocchio_default.so" Eigen3::Eigen)
  set(FFSM_PINOCCHIO ffsm_pinocchio)
else()
  find_package(pinocchio REQUIRED)
  set(FFSM_PINOCCHIO pinocchio::pinocchio_default)
endif()
# boost.python: only its converter registry, to reach the pinocchio::Model inside a pin.Model.
set(_ffsm_bp "python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR}")
find_package(Boost QUIET COMPONENTS ${_ffsm_bp})
if(Boost_FOUND)
  set(FFSM_BOOST_PYTHON Boost::${_ffsm_bp})
else()
  find_package(Boost REQUIRED COMPONENTS python3)
  set(FFSM_BOOST_PYTHON Boost::python3)
endif()

pybind11_add_module(_ffsm_kernel MODULE src/kernel.cpp)
# pinocchio_default: the algorithms come from the library's explicit instantiations
# (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION), nothing of Pinocchio is compiled here.
target_link_libraries(_ffsm_kernel PRIVATE ${FFSM_PINOCCHIO} ${FFSM_BOOST_PYTHON})
# No -march=native: the object layout (Eigen alignment) must match the installed libpinocchio.
target_compile_options(_ffsm_kernel PRIVATE -O2)
if(FFSM_CMEEL_PREFIX)
  set_target_properties(_ffsm_kernel PROPERTIES
    INSTALL_RPATH "${FFSM_CMEEL_PREFIX}/lib" BUILD_WITH_INSTALL_RPATH OFF)
endif()

ament_python_install_package(${PROJECT_NAME})
install(TARGETS _ffsm_kernel LIBRARY DESTINATION "${PYTHON_INSTALL_DIR}/${PROJECT_NAME}")

ament_package()
