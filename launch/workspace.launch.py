"""Launch the cdpr_workspace node.

    ros2 launch cdpr_workspace workspace.launch.py
    ros2 launch cdpr_workspace workspace.launch.py namespace:=crane1 robot_file:=/path/robot.yaml record:=true

Arguments: ``namespace`` (default: none), ``robot_file`` (default: empty, the
built-in MARIONET-CRANE), ``params_file`` (default: the package's
config/node_defaults.yaml, the parameter table of docs/ros.md; config/cdpr_workspace.yaml
is ``make run``'s, with a 1 cm start-up section), ``record`` (true/false, default false: bags under
``bag_directory``, default ``bags``), ``log_level`` (default info).

launch is not installable on the machines this package is developed on; the
tests check that the node executable accepts exactly the arguments this file's
Node() passes (namespace, params file, parameters, remaps), not this file itself.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node"),
        DeclareLaunchArgument("robot_file", default_value="",
                              description="robot YAML file; empty: the built-in MARIONET-CRANE"),
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([FindPackageShare("cdpr_workspace"), "config", "node_defaults.yaml"]),
            description="ROS parameter file (cdpr_workspace: ros__parameters: layout)"),
        DeclareLaunchArgument("record", default_value="false", description="record every published border"),
        DeclareLaunchArgument("bag_directory", default_value="bags", description="where bags are created"),
        DeclareLaunchArgument("log_level", default_value="info", description="debug, info, warn, error"),
    ]
    node = Node(
        package="cdpr_workspace",
        executable="workspace_node",
        name="cdpr_workspace",
        namespace=LaunchConfiguration("namespace"),
        parameters=[
            LaunchConfiguration("params_file"),
            {"robot_file": LaunchConfiguration("robot_file"),
             "record": LaunchConfiguration("record"),
             "bag_directory": LaunchConfiguration("bag_directory")},
        ],
        arguments=["--ros-args", "--log-level", LaunchConfiguration("log_level")],
        output="screen",
        emulate_tty=True,
    )
    return LaunchDescription(arguments + [node])
