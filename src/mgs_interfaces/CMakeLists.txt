cmake_minimum_required(VERSION 3.8)
project(mgs_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/CurrentReference.msg"
  "msg/DriveFrame.msg"
  "msg/DrivetrainState.msg"
  "msg/VibrationFrame.msg"
  "msg/ConditionIndicators.msg"
  "msg/Indicator.msg"
  "msg/IndicatorArray.msg"
  "msg/ScenarioEvent.msg"
  "msg/LockstepGrant.msg"
  "msg/LockstepProgress.msg"
  "srv/Step.srv"
  "srv/Seek.srv"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
