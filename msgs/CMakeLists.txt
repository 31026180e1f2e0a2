cmake_minimum_required(VERSION 3.8)
project(wgail_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/DemoWeight.msg"
  "msg/DemoWeights.msg"
  "msg/EnvSpec.msg"
  "msg/EpisodeEvent.msg"
  "msg/Observation.msg"
  "msg/RecorderStatus.msg"
  "msg/SimStatus.msg"
  "msg/StepRecord.msg"
  "msg/TrainerStatus.msg"
  "srv/MarkDemo.srv"
  "srv/Reset.srv"
  "srv/Step.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
