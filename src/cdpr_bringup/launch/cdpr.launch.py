"""ros2 launch cdpr_bringup cdpr.launch.py [record:=true] [bag_name:=NAME] [scenario:=icra2021] [viz:=true]

For a real ROS 2 Jazzy install (the PyPI wheels used by `make demo` have no `launch` package;
there `bringup` / `demo` of cdpr_bringup do the same job). Starts model_node, planner_node,
controller_node, with record:=true recorder_node and with viz:=true viz_node (the Foxglove
view on ws://localhost:8765, docs/visualization.md), each with its parameter file from
share/cdpr_model/config/. Then plan with
  ros2 service call /cdpr/plan_path cdpr_interfaces/srv/PlanPath \
    "{goal: {position: {x: 1.8, y: 3.6, z: 0.1}, orientation: {w: 1.0}}}"

Every node is required: when one exits on its own (a crash, a bad parameter), the whole launch
shuts down (OnProcessExit -> Shutdown), so no half suite keeps running (a controller without a
model, a recorder of nothing). Ctrl-C: the terminal sends SIGINT to launch and every node, launch
sends each node its own SIGINT right after; each node takes the first as a clean stop, ignores
the repeats, drains its publishers and exits with code 0 within about a second ("process has
finished cleanly"); the recorder closes its bag once the others have gone. A node that exits
while the launch is already shutting down is expected and triggers nothing. docs/setup.md
("Stopping") says how stops work; tests/integration/test_shutdown_signals.py sends the same
signals to the five nodes.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _required(node, name):
    """The launch shuts down when ``node`` exits on its own, whatever its exit code (a node that
    stops because the launch is shutting down, e.g. after Ctrl-C, triggers nothing)."""
    def on_exit(event, context):
        if context.is_shutdown:
            return None
        return [LogInfo(msg=f"cdpr.launch.py: {name} exited (exit code {event.returncode}); "
                            "shutting the suite down"),
                EmitEvent(event=Shutdown(reason=f"{name}, a required node, exited"))]
    return RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_exit))


NAMES = ("model_node", "planner_node", "controller_node", "recorder_node", "viz_node")


def generate_launch_description():
    config = os.path.join(get_package_share_directory("cdpr_model"), "config")
    scenario = LaunchConfiguration("scenario")
    nodes = [
        Node(package="cdpr_model", executable="model_node", name="model_node", output="screen",
             parameters=[os.path.join(config, "model.yaml"), {"scenario": scenario}]),
        Node(package="cdpr_planner", executable="planner_node", name="planner_node", output="screen",
             parameters=[os.path.join(config, "planner.yaml"), {"scenario": scenario}]),
        Node(package="cdpr_controller_sim", executable="controller_node", name="controller_node", output="screen",
             parameters=[os.path.join(config, "controller.yaml"), {"scenario": scenario}]),
        Node(package="cdpr_bringup", executable="recorder_node", name="recorder_node", output="screen",
             parameters=[os.path.join(config, "recorder.yaml"), {"bag_name": LaunchConfiguration("bag_name")}],
             condition=IfCondition(LaunchConfiguration("record"))),
        Node(package="cdpr_bringup", executable="viz_node", name="viz_node", output="screen",
             parameters=[os.path.join(config, "viz.yaml")], condition=IfCondition(LaunchConfiguration("viz"))),
    ]
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="icra2021",
                              description="scenario of config/scenarios for all nodes"),
        DeclareLaunchArgument("record", default_value="false", description="record the run to runs/<bag_name>"),
        DeclareLaunchArgument("bag_name", default_value="", description="bag directory name ('' = timestamp)"),
        DeclareLaunchArgument("viz", default_value="false", description="serve the live 3-D view for Foxglove (viz_node)"),
        *nodes,
        *[_required(n, name) for n, name in zip(nodes, NAMES)],
    ])
