"""The joint-space keyframe sequence contract (defined in watschel_ik.sequence, the base package)."""
from watschel_ik.sequence import (JOINT_NAMES, LIMIT_TOL, KeyframeSequence, SequenceError, split_seconds,
                                  trajectory_arrays, trajectory_msg)

__all__ = ["JOINT_NAMES", "LIMIT_TOL", "KeyframeSequence", "SequenceError", "split_seconds", "trajectory_arrays",
           "trajectory_msg"]
