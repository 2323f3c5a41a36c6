"""watschel_lip: 3D-LIP walking pattern generation (Kajita, modified foot placement) for Watschel.

Pure library: lip (dynamics and planner), config (parameter files), mapping (plan -> task-space
keyframes), plot (the paper's Fig. 6). Only lip_node imports rclpy.
"""
from .lip import LipPlan, LipSample, lip_state, modified_placement, plan, time_constant, walk_primitive

__all__ = ["LipPlan", "LipSample", "lip_state", "modified_placement", "plan", "time_constant",
           "walk_primitive"]
