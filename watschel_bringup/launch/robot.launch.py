"""The real robot: `ros2 launch watschel_bringup robot.launch.py [port:=/dev/ttyUSB0] [gait:=waddle]
[profile:=real]`.

keyframe_publisher plays the gait file's keyframes (IK inside) on keyframe_sequence; servo_bridge_node
uploads each sequence over the serial port to the ATmega328P firmware and plays it. Parameters:
watschel_bringup/config/keyframe_publisher.yaml and servo_bridge.yaml.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from watschel_keyframes.gait import DEFAULT_GAIT


def config(package: str, name: str) -> str:
    """A parameter file in `package`'s installed share/<package>/config."""
    return os.path.join(get_package_share_directory(package), "config", name)


def text(name: str) -> ParameterValue:
    """A launch argument passed on as a string parameter (never re-read as YAML)."""
    return ParameterValue(LaunchConfiguration(name), value_type=str)


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("port", default_value="/dev/ttyUSB0", description="serial port of the Nano/Uno"),
        DeclareLaunchArgument("gait", default_value=DEFAULT_GAIT, description="gait file or name in config/gaits/"),
        DeclareLaunchArgument("profile", default_value="real", description="timing profile of the gait"),
        Node(package="watschel_keyframes", executable="keyframe_publisher", output="screen",
             parameters=[config("watschel_bringup", "keyframe_publisher.yaml"),
                         {"gait": text("gait"), "profile": text("profile")}]),
        Node(package="watschel_servo_bridge", executable="servo_bridge_node", output="screen",
             parameters=[config("watschel_bringup", "servo_bridge.yaml"), {"port": text("port")}]),
    ])
