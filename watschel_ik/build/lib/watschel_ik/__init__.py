"""Watschel base package: geometry/calibration loader, kinematics, and the keyframe-sequence contract."""
from .config import (JOINT_NAMES, ConfigError, Geometry, ServoCalibration, config_dir, load_geometry,
                     load_servos)
from .kinematics import POSE_NAMES, UnreachableError, forward, grid_step, inverse, leg_lengths
from .sequence import KeyframeSequence, SequenceError

__all__ = ["JOINT_NAMES", "POSE_NAMES", "ConfigError", "Geometry", "KeyframeSequence", "SequenceError",
           "ServoCalibration", "UnreachableError", "config_dir", "forward", "grid_step", "inverse", "leg_lengths",
           "load_geometry", "load_servos"]
