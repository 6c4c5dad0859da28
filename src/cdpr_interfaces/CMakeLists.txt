cmake_minimum_required(VERSION 3.16)
project(cdpr_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(shape_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(action_msgs REQUIRED)

# Messages come first: the services and actions refer to them.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Margins.msg"
  "msg/Obstacle.msg"
  "msg/PlannerStats.msg"
  "msg/ControllerStatus.msg"
  "msg/JointTolerance.msg"
  "msg/SceneOperation.msg"
  "msg/PlanningScene.msg"
  "srv/PlanPath.srv"
  "srv/EvaluatePose.srv"
  "srv/ApplyScene.srv"
  "srv/CheckPath.srv"
  "action/FollowCableTrajectory.action"
  "action/ComputePath.action"
  DEPENDENCIES std_msgs geometry_msgs nav_msgs shape_msgs trajectory_msgs builtin_interfaces action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
