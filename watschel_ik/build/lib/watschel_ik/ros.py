"""ROS 2 side of the keyframe contract shared by every node: topic names, QoS, node main loop.

rclpy is imported here and in the *_node modules only; the rest of watschel_ik is a pure library.
"""
from __future__ import annotations

import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

TOPIC = "keyframe_sequence"            # joint space: [right_hip, right_knee, left_hip, left_knee] (rad)
TASK_TOPIC = "task_keyframe_sequence"  # task space: [hip_z, alpha, stepp_diff_1, stepp_diff_2] (m, rad, m, m)


def sequence_qos() -> QoSProfile:
    """Reliable + transient_local, depth 1: a late subscriber still gets the last sequence."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def spin_until(node, predicate, timeout: float, executor=None) -> bool:
    """Spin `node` until predicate() is true or `timeout` seconds pass; returns predicate()."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05, executor=executor)
    return predicate()


def run_node(node_factory, args=None) -> int:
    """main() body shared by every Watschel node: init, spin, clean exit on Ctrl-C and SIGTERM."""
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    node = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
