<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cdpr_bringup</name>
  <version>0.1.0</version>
  <description>Start-up, recording, replay and review of the cdpr-afg suite (no algorithms here).</description>
  <maintainer email="maintainers@cdpr-afg.example.org">cdpr-afg maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cdpr_model</exec_depend>
  <exec_depend>launch</exec_depend>      <!-- only for launch/cdpr.launch.py on a real Jazzy install -->
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>cdpr_planner</exec_depend>
  <exec_depend>cdpr_controller_sim</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>shape_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>cdpr_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- mcap, mcap-ros2-support, rosbags and foxglove-sdk (viz_node) have no apt/rosdep packages: they come from pip, see requirements/lock.txt. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
