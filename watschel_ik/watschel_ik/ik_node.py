"""ik_node: task-space keyframe sequences in, joint-space sequences out.

Subscribes `task_keyframe_sequence` (trajectory_msgs/JointTrajectory, joint_names
hip_z, alpha, stepp_diff_1, stepp_diff_2) and publishes `keyframe_sequence` in joint space.
An unreachable keyframe is logged with its index and reason, and nothing is published.
Parameter: method (grid | analytic).
"""
import sys

import numpy as np
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from watschel_core.config import load_geometry, load_servos
from watschel_core.names import POSE_NAMES, TASK_TOPIC, TOPIC
from watschel_core.ros import run_node, sequence_qos
from watschel_core.sequence import KeyframeSequence, trajectory_arrays

from .kinematics import inverse


def task_to_joint(msg, geometry, servos, method="grid") -> KeyframeSequence:
    """Convert a task-space JointTrajectory to a validated joint-space KeyframeSequence (ValueError if not)."""
    names, times, rows = trajectory_arrays(msg)
    if sorted(names) != sorted(POSE_NAMES):
        raise ValueError(f"joint_names must be {list(POSE_NAMES)} (any order), got {names}")
    poses = rows[:, [names.index(n) for n in POSE_NAMES]]
    try:
        q = inverse(poses, geometry, method=method, servos=servos)
    except ValueError as e:
        raise ValueError(f"keyframe {e.index[0] if getattr(e, 'index', ()) else '?'} unreachable: {e}") from None
    return KeyframeSequence(times, q).validate(geometry)


class IkNode(Node):
    def __init__(self):
        super().__init__("ik_node")
        self.declare_parameter("method", "grid")
        self.geometry, self.servos = load_geometry(), load_servos()
        self.pub = self.create_publisher(JointTrajectory, TOPIC, sequence_qos())
        self.sub = self.create_subscription(JointTrajectory, TASK_TOPIC, self.on_task, sequence_qos())

    def on_task(self, msg: JointTrajectory) -> None:
        try:
            seq = task_to_joint(msg, self.geometry, self.servos, self.get_parameter("method").value)
        except ValueError as e:
            self.get_logger().error(f"rejected task sequence, nothing published: {e}")
            return
        self.pub.publish(seq.to_msg())
        self.get_logger().info(f"published {len(seq)} joint keyframes, {seq.duration:.3f} s, "
                               f"max |delta| {np.degrees(np.abs(seq.positions).max()):.1f} deg")


def main(args=None):
    return run_node(IkNode, args)


if __name__ == "__main__":
    sys.exit(main())
