"""The keyframe studio: the paper's GUI for IK variables and joint angles, as a local web page.

model.py holds the state (no GUI, testable), app.py the viser page, cli.py `watschel-studio`.
"""
from .model import GaitDocument, PoseState, RobotBody, StudioError

__all__ = ["GaitDocument", "PoseState", "RobotBody", "StudioError"]
