# The drive's messages, built the usual way in a ROS 2 Jazzy colcon workspace. Without a ROS
# install, `make` builds the same .msg files into the venv (build_in_venv.py).
cmake_minimum_required(VERSION 3.8)
project(bldc_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(rcl_interfaces REQUIRED)

file(GLOB msg_files RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg")
list(SORT msg_files)
rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  DEPENDENCIES builtin_interfaces std_msgs rcl_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
