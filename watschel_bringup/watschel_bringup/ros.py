"""The main job's ROS side: wait for the twin's walk report."""
from __future__ import annotations

import json
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from watschel_core.ros import sequence_qos


def receive_report(timeout: float, procs=()) -> dict | None:
    """Wait for the twin's walk_report (std_msgs/String JSON, latched); None on timeout or a dead process."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    got = []
    try:
        node = Node("watschel_demo_report", context=ctx)
        node.create_subscription(String, "walk_report", lambda m: got.append(m.data), sequence_qos())
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        end = time.monotonic() + timeout
        while not got and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
            if any(p.poll() is not None for p in procs):
                break
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return json.loads(got[0]) if got else None
