"""Watschel keyframes: gait files (keyframes in IK variables, timing profiles) and their ROS 2 publishing."""
from .gait import Gait, GaitError, gait_path, load_gait

__all__ = ["Gait", "GaitError", "gait_path", "load_gait"]
