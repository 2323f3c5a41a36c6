"""ik_node: task-space keyframe sequences in, joint-space sequences out.

Subscribes `task_keyframe_sequence` (trajectory_msgs/JointTrajectory, joint_names
hip_z, alpha, stepp_diff_1, stepp_diff_2) and publishes `keyframe_sequence` in joint space.
An unreachable keyframe, or times outside the sequence contract (docs/sequence.md), is logged
with its index and reason, and nothing is published.
Parameter: method (grid | lattice | analytic). A bad value at start is one line and exit status 2;
a bad value set at runtime is refused with the reason, and the node keeps the old one.
"""
import sys

import numpy as np
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from watschel_core.config import load_geometry, load_servos
from watschel_core.names import POSE_NAMES, TASK_TOPIC, TOPIC
from watschel_core.numbers import one_of
from watschel_core.ros import declare_checked, guard_parameters, parameter_values, run_node, sequence_qos
from watschel_core.sequence import KeyframeSequence, check_count, check_times, trajectory_arrays

from .kinematics import METHODS, inverse


def task_to_joint(msg, geometry, servos, method="grid") -> KeyframeSequence:
    """Convert a task-space JointTrajectory to a validated joint-space KeyframeSequence (ValueError if not)."""
    names, times, rows = trajectory_arrays(msg)
    if sorted(names) != sorted(POSE_NAMES):
        raise ValueError(f"joint_names must be {list(POSE_NAMES)} (any order), got {names}")
    check_count(len(times), geometry.max_keyframes, "task sequence")
    check_times(times, geometry.max_dt)  # before any IK: the contract's time bounds
    poses = rows[:, [names.index(n) for n in POSE_NAMES]]
    try:
        q = inverse(poses, geometry, method=method, servos=servos)
    except ValueError as e:
        raise ValueError(f"keyframe {e.index[0] if getattr(e, 'index', ()) else '?'} unreachable: {e}") from None
    return KeyframeSequence(times, q).validate(geometry)


def check_method(values: dict) -> str:
    return one_of(values["method"], "parameter 'method'", METHODS)


class IkNode(Node):
    def __init__(self):
        super().__init__("ik_node")
        declare_checked(self, {"method": "grid"}, {"method": " | ".join(METHODS)})
        self.method = check_method(parameter_values(self, ["method"]))  # ValueError: exit 2
        guard_parameters(self, ["method"], check_method, self._set_method)
        self.geometry, self.servos = load_geometry(), load_servos()
        self.pub = self.create_publisher(JointTrajectory, TOPIC, sequence_qos())
        self.sub = self.create_subscription(JointTrajectory, TASK_TOPIC, self.on_task, sequence_qos())

    def _set_method(self, method: str) -> None:
        self.method = method

    def on_task(self, msg: JointTrajectory) -> None:
        try:
            seq = task_to_joint(msg, self.geometry, self.servos, self.method)
        except ValueError as e:
            self.get_logger().error(f"rejected task sequence, nothing published: {e}")
            return
        self.pub.publish(seq.to_msg())
        self.get_logger().info(f"published {len(seq)} joint keyframes, {seq.duration:.3f} s, "
                               f"max |delta| {np.degrees(np.abs(seq.positions).max()):.1f} deg")


def main(args=None):
    return run_node(IkNode, args, name="ik_node")


if __name__ == "__main__":
    sys.exit(main())
