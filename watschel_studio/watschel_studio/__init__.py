"""The keyframe studio: the paper's GUI for IK variables and joint angles, as a local web page.

editing.py holds the editing state (PoseState, GaitDocument; no GUI, testable), body.py the robot's
drawing geometry (RobotBody), app.py the viser page, cli.py `watschel-studio`.
"""
from .body import RobotBody
from .editing import GaitDocument, PoseState, StudioError

__all__ = ["GaitDocument", "PoseState", "RobotBody", "StudioError"]
