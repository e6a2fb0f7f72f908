"""The moto_vib node on a ROS 2 Jazzy install.

    ros2 launch moto_vib_ros moto_vib.launch.py
    ros2 launch moto_vib_ros moto_vib.launch.py namespace:=bike1 mode:=imu_seat use_sim_time:=true

Arguments: ``mode`` (road | imu_seat | imu_axles), ``model`` (a model YAML; "" = the paper's model),
``record_dir`` ("" = ./moto_vib_<date>_<time>), ``use_sim_time``, ``namespace`` (every topic but
/diagnostics and /clock moves under it) and ``params_file`` (default: the installed
config/moto_vib_node.yaml, keyed ``/**`` so it applies under any namespace).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

MODES = ["road", "imu_seat", "imu_axles"]  # moto_vib_ros.dynamics.statespace.MODES (a test keeps them equal)


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory("moto_vib_ros")
    arguments = [
        DeclareLaunchArgument("mode", default_value="road", choices=MODES,
                              description="what drives the model: road profiles, the seat IMU, or the axle IMUs"),
        DeclareLaunchArgument("model", default_value="", description="model YAML; empty = the paper's model"),
        DeclareLaunchArgument("record_dir", default_value="",
                              description="MCAP recording folder; empty = ./moto_vib_<date>_<time>"),
        DeclareLaunchArgument("use_sim_time", default_value="false", choices=["true", "false"],
                              description="follow /clock (replayed bags)"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node and its topics"),
        DeclareLaunchArgument("params_file", default_value=os.path.join(share, "config", "moto_vib_node.yaml"),
                              description="parameters file (keyed /**)"),
    ]
    node = Node(
        package="moto_vib_ros",
        executable="moto_vib_node",
        name="moto_vib",
        namespace=LaunchConfiguration("namespace"),
        output="screen",
        parameters=[
            LaunchConfiguration("params_file"),
            {
                "mode": ParameterValue(LaunchConfiguration("mode"), value_type=str),
                "model": ParameterValue(LaunchConfiguration("model"), value_type=str),
                "record_dir": ParameterValue(LaunchConfiguration("record_dir"), value_type=str),
                "use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool),
            },
        ],
    )
    return LaunchDescription([*arguments, node])
