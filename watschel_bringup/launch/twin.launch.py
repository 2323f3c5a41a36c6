"""The digital twin fed over ROS 2: `ros2 launch watschel_bringup twin.launch.py [gait:=waddle] [profile:=real]
[servo_speed:=0] [foot:=tpu_mat] [source:=gait|lip]`.

The waddle meets the twin's constraints with `profile:=speed_400 servo_speed:=400` (a 400 deg/s servo, assumed, as
`make demo` plays it); servo_speed 0 is the twin's own servo (the paper's 50 deg/s, or config/servo_identified.yaml).

source:=gait (default): keyframe_publisher plays the gait file's keyframes (IK inside) on keyframe_sequence.
source:=lip: lip_node plans the paper's 3D-LIP walk (config/lip_paper.yaml) on task_keyframe_sequence and
ik_node turns it into keyframe_sequence. Either way twin_node walks it in MuJoCo and publishes
joint_states, gcom, base_pose and /clock. Parameters: watschel_bringup/config/*.yaml.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import EqualsSubstitution, LaunchConfiguration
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
    source = LaunchConfiguration("source")
    return LaunchDescription([
        DeclareLaunchArgument("gait", default_value=DEFAULT_GAIT, description="gait file or name in config/gaits/"),
        DeclareLaunchArgument("profile", default_value="real", description="timing profile of the gait"),
        DeclareLaunchArgument("servo_speed", default_value="0.0",
                              description="twin_node's servo speed, deg/s (0 = the twin's servo)"),
        DeclareLaunchArgument("foot", default_value="", description="foot design of config/feet.yaml ('' = default)"),
        DeclareLaunchArgument("source", default_value="gait", choices=["gait", "lip"],
                              description="gait: keyframe_publisher; lip: lip_node + ik_node"),
        Node(package="watschel_keyframes", executable="keyframe_publisher", output="screen",
             condition=IfCondition(EqualsSubstitution(source, "gait")),
             parameters=[config("watschel_bringup", "keyframe_publisher.yaml"),
                         {"gait": text("gait"), "profile": text("profile")}]),
        Node(package="watschel_lip", executable="lip_node", output="screen",
             condition=IfCondition(EqualsSubstitution(source, "lip")),
             parameters=[config("watschel_core", "lip_paper.yaml")]),
        Node(package="watschel_ik", executable="ik_node", output="screen",
             condition=IfCondition(EqualsSubstitution(source, "lip")),
             parameters=[config("watschel_bringup", "ik_node.yaml")]),
        Node(package="watschel_sim", executable="twin_node", output="screen",
             parameters=[config("watschel_bringup", "twin_node.yaml"), {"foot": text("foot"),
                         "servo_speed": ParameterValue(LaunchConfiguration("servo_speed"), value_type=float)}]),
    ])
