cmake_minimum_required(VERSION 3.16)
project(cdpr_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(shape_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

# Margins and Obstacle come first: PlanPath, EvaluatePose and each other refer to them.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Margins.msg"
  "msg/Obstacle.msg"
  "msg/PlannerStats.msg"
  "msg/ControllerStatus.msg"
  "srv/PlanPath.srv"
  "srv/EvaluatePose.srv"
  DEPENDENCIES std_msgs geometry_msgs nav_msgs shape_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
