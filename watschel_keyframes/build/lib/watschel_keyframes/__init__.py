"""Watschel keyframes: the joint-space sequence contract, gait files, and their ROS 2 publishing."""
from .gait import Gait, GaitError, gait_path, load_gait
from .sequence import JOINT_NAMES, KeyframeSequence, SequenceError

__all__ = ["JOINT_NAMES", "Gait", "GaitError", "KeyframeSequence", "SequenceError", "gait_path", "load_gait"]
