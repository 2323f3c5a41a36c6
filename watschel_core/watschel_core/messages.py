"""ROS message conversion (trajectory_msgs, builtin_interfaces; no rclpy): the contract on the wire."""
from __future__ import annotations

import math

from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .config import load_geometry
from .sequence import check_times

INT32_MAX = 2**31 - 1  # the sec field of builtin_interfaces Time and Duration is an int32


def split_seconds(t: float) -> tuple[int, int]:
    """(sec, nanosec) of a time in seconds, rounded to the nanosecond: the fields of ROS Time/Duration.

    ValueError for a time that is not finite or whose seconds do not fit the int32 `sec` field
    (on the wire it would wrap to a negative time).
    """
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"time {t} s is not finite")
    ns = int(round(t * 1e9))
    sec, nanosec = ns // 10**9, ns % 10**9
    if not -INT32_MAX - 1 <= sec <= INT32_MAX:
        raise ValueError(f"time {t:g} s does not fit a ROS time (int32 seconds, |t| < 2^31 s)")
    return sec, nanosec


def trajectory_msg(times, rows, names, frame_id: str = "", max_dt: float | None = None):
    """A JointTrajectory with one point per keyframe: positions = rows[k], time_from_start = times[k].

    The times must keep the sequence contract (watschel_core.sequence.check_times: finite, t0 >= 0,
    strictly increasing, no step longer than max_dt, default sequence.max_dt of config/watschel.yaml):
    SequenceError (a ValueError) naming the keyframe otherwise, and no message is built.
    """
    check_times(times, load_geometry().max_dt if max_dt is None else max_dt)
    msg = JointTrajectory()
    msg.header.frame_id = frame_id
    msg.joint_names = list(names)
    for t, q in zip(times, rows):
        sec, nanosec = split_seconds(t)
        msg.points.append(JointTrajectoryPoint(
            positions=[float(v) for v in q], time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return msg
