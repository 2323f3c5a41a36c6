"""The script API: publish a sequence from a script, or wait for one (rclpy).

    from watschel_keyframes import load_gait
    from watschel_keyframes.ros import publish_sequence
    publish_sequence(load_gait("paper").joint_sequence("real"))
"""
from __future__ import annotations

import time

import rclpy
from trajectory_msgs.msg import JointTrajectory

from watschel_core.names import TOPIC
from watschel_core.ros import sequence_qos, spin_until
from watschel_core.sequence import KeyframeSequence

__all__ = ["publish_sequence", "receive_sequence"]


def publish_sequence(seq: KeyframeSequence, topic: str = TOPIC, wait_for_subscribers: int = 1,
                     timeout: float = 5.0, linger: float = 0.5, node_name: str = "watschel_script") -> int:
    """Validate and publish one sequence from a script; returns the number of matched subscribers.

    Initialises rclpy if needed, waits up to `timeout` s for `wait_for_subscribers` subscribers,
    publishes (latched), keeps the publisher alive `linger` s so reliable delivery completes, and
    shuts down what it started. Raises SequenceError for an invalid sequence (nothing is sent).
    """
    seq.validate()
    started = not rclpy.ok()
    if started:
        rclpy.init()
    node = rclpy.create_node(node_name)
    try:
        pub = node.create_publisher(JointTrajectory, topic, sequence_qos())
        spin_until(node, lambda: pub.get_subscription_count() >= wait_for_subscribers, timeout)
        pub.publish(seq.to_msg())
        end = time.monotonic() + linger
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        return pub.get_subscription_count()
    finally:
        node.destroy_node()
        if started:
            rclpy.try_shutdown()


def receive_sequence(topic: str = TOPIC, timeout: float = 10.0, node_name: str = "watschel_listener"):
    """Wait up to `timeout` s for the (latched) sequence on `topic`; returns the JointTrajectory or None."""
    started = not rclpy.ok()
    if started:
        rclpy.init()
    node = rclpy.create_node(node_name)
    got = []
    try:
        node.create_subscription(JointTrajectory, topic, got.append, sequence_qos())
        spin_until(node, lambda: bool(got), timeout)
        return got[0] if got else None
    finally:
        node.destroy_node()
        if started:
            rclpy.try_shutdown()
