cmake_minimum_required(VERSION 3.8)
project(ccc_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BasicSafetyMessage.msg"
  "msg/PathHistoryPoint.msg"
  "msg/RadarTrack.msg"
  "msg/VehicleState.msg"
  "msg/LinkUse.msg"
  "msg/DesiredState.msg"
  "msg/ActuatorCommand.msg"
  "msg/SenderLink.msg"
  "msg/PerceptionReport.msg"
  "msg/SimTruth.msg"
  "msg/GainCertificate.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
