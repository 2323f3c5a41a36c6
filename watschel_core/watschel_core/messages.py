"""ROS message conversion (trajectory_msgs, builtin_interfaces; no rclpy): the contract on the wire."""
from __future__ import annotations

from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def split_seconds(t: float) -> tuple[int, int]:
    """(sec, nanosec) of a time in seconds, rounded to the nanosecond: the fields of ROS Time/Duration."""
    ns = int(round(float(t) * 1e9))
    return ns // 10**9, ns % 10**9


def trajectory_msg(times, rows, names, frame_id: str = ""):
    """A JointTrajectory with one point per keyframe: positions = rows[k], time_from_start = times[k]."""
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.joint_names = list(names)
    for t, q in zip(times, rows):
        sec, nanosec = split_seconds(t)
        msg.points.append(JointTrajectoryPoint(
            positions=[float(v) for v in q], time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return msg
