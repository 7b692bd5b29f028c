# cpg_msgs: the message types of the CPG walker graph (state, commands, CPG internals, metrics).
cmake_minimum_required(VERSION 3.8)
project(cpg_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

set(msg_files
  msg/CpgState.msg
  msg/Disturbance.msg
  msg/GaitMetrics.msg
  msg/HipEffortCommand.msg
  msg/SectionCrossing.msg
  msg/WalkerState.msg
)

set(srv_files
  srv/Disturb.srv
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  ${srv_files}
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
