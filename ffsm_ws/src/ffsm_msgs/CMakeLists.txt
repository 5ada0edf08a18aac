cmake_minimum_required(VERSION 3.16)
project(ffsm_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BindingConstraint.msg"
  "msg/ConstraintCapacity.msg"
  "msg/ConstraintLimits.msg"
  "msg/ConstraintMargins.msg"
  "msg/DurationCapacity.msg"
  "msg/FamilyLimit.msg"
  "msg/FamilyMargin.msg"
  "msg/FeasibilityResult.msg"
  "msg/InitialConfigurationResult.msg"
  "msg/JointDescription.msg"
  "msg/MlccResult.msg"
  "msg/MotionPlan.msg"
  "msg/PayloadSpec.msg"
  "msg/PsoSettings.msg"
  "msg/SearchSettings.msg"
  "msg/TaskDefinition.msg"
  "srv/CapacityVsDuration.srv"
  "srv/CheckPayloadFeasibility.srv"
  "srv/DescribeRobot.srv"
  "srv/EvaluateMlcc.srv"
  "srv/OptimizeInitialConfiguration.srv"
  "srv/PlanMotion.srv"
  "srv/SolveInitialConfiguration.srv"
  "srv/TimeOptimalTiming.srv"
  "action/AnalyzeCapacity.action"
  "action/ComputeAtlas.action"
  "action/OptimizeInitialConfiguration.action"
  "action/OptimizeTrajectory.action"
  DEPENDENCIES builtin_interfaces geometry_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
