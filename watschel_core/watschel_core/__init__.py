"""Watschel's shared base: geometry and servo config, the checked number reader, the share-directory
finder, the keyframe-sequence contract and the names every package uses. No rclpy here: the ROS
helpers are in watschel_core.ros, message conversion in watschel_core.messages."""
from .config import ConfigError, Geometry, ServoCalibration, config_dir, load_geometry, load_servos, read_yaml
from .names import JOINT_NAMES, LEG_NAMES, POSE_NAMES, TASK_TOPIC, TOPIC
from .numbers import number, positive
from .sequence import KeyframeSequence, SequenceError

__all__ = ["JOINT_NAMES", "LEG_NAMES", "POSE_NAMES", "TASK_TOPIC", "TOPIC", "ConfigError", "Geometry",
           "KeyframeSequence", "SequenceError", "ServoCalibration", "config_dir", "load_geometry", "load_servos",
           "number", "positive", "read_yaml"]
